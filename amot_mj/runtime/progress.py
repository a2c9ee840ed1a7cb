"""The one progress logger of every trainer: progress.csv, a tqdm bar, optional TensorBoard.

``progress.csv`` has one row per finished training episode: ``env_steps`` (environment control
steps so far), ``wall_s`` (training wall time, carried over on resume), ``episode_reward`` and
``episode_vdm2c`` (the episode's mean VDM2C). `scripts/plot_curves.py` reads it.

Every checkpoint flushes and fsyncs the log (`sync`, called by
`amot_mj.runtime.run_folders.commit_checkpoint`) and records its size; a resumed run truncates the log
to that size, so the rows of steps after the checkpoint (which the run repeats) never appear
twice, and no row before it is lost.
"""

from __future__ import annotations

import csv
import os
import time
from pathlib import Path

import numpy as np
from tqdm.auto import tqdm

from amot_mj.runtime.run_folders import (
    OPEN_LOGS as _OPEN,  # the open log of each run folder (resolved)
)
from amot_mj.runtime.run_folders import sync_progress as sync  # noqa: F401  (flush and fsync a run's log)

COLUMNS = ("env_steps", "wall_s", "episode_reward", "episode_vdm2c")


def _rewind(run_dir: Path, total: int) -> None:
    """Before a resumed run appends: keep the rows its checkpoint covers, refuse another
    total."""
    from amot_mj.runtime.run_folders import check_total, read_latest

    f = Path(run_dir) / "progress.csv"
    if not f.is_file():
        return
    rec = read_latest(run_dir) if (Path(run_dir) / "checkpoints" / "latest.json").is_file() \
        else None
    if rec is not None:
        check_total(run_dir, total)
        keep = rec.get("progress_bytes")  # absent in records of an older amot_mj: keep all
    else:
        keep = 0  # no checkpoint: the run starts again from step 0
    if keep is not None and f.stat().st_size > keep:
        with open(f, "r+b") as fh:
            fh.truncate(keep)


def _last_rows(f: Path, window: int) -> tuple[list[float], list[float]]:
    """The returns and VDM2C of the last ``window`` episodes already logged (a resumed run's
    recent episodes, so that a run resumed at its end still reports them)."""
    if not f.is_file():
        return [], []
    with open(f, newline="") as fh:
        rows = [r for r in csv.reader(fh) if len(r) == len(COLUMNS) and r[0] != COLUMNS[0]]
    try:
        tail = [(float(r[2]), float(r[3])) for r in rows[-window:]]
    except ValueError:  # a hand-edited log: no recent episodes rather than a wrong figure
        return [], []
    return [r for r, _ in tail], [v for _, v in tail]


class ProgressLog:
    """Append-only progress of one run.

    A resumed run's ``progress.csv`` is first cut back to the size its checkpoint recorded.

    Args:
        run_dir: The run folder; ``progress.csv`` (and ``tb/``) go there.
        total: The run's budget in control steps: the bar's total, and on resume the
            ``--total-steps`` its checkpoint record must hold.
        start: Steps already done (a resumed run's): where the bar starts.
        wall_offset: Wall seconds of the earlier sessions of a resumed run, added to
            `wall_s`.
        show: Whether to show the tqdm bar.
        tensorboard: Whether episode and update scalars go to ``<run_dir>/tb``; False where
            the trainer logs TensorBoard itself (SB3).
        window: The last episodes averaged in the bar's reward and VDM2C.

    Raises:
        RunMismatchError: A resumed run's checkpoint record holds another total.
    """

    def __init__(self, run_dir: Path, total: int, start: int = 0, wall_offset: float = 0.0,
                 show: bool = True, tensorboard: bool = True, window: int = 20):
        self.run_dir = Path(run_dir)
        self.total = int(total)
        _rewind(self.run_dir, self.total)
        self.t0, self.offset = time.perf_counter(), float(wall_offset)
        self.csv_file = open(self.run_dir / "progress.csv", "a", newline="")  # noqa: SIM115
        _OPEN[self.run_dir.resolve()] = self
        self.csv = csv.writer(self.csv_file)
        if self.csv_file.tell() == 0:
            self.csv.writerow(COLUMNS)
        self.tb = None
        if tensorboard:
            from amot_mj.extras import import_extra

            tb = import_extra("torch.utils.tensorboard", "train", "TensorBoard logging")
            self.tb = tb.SummaryWriter(str(self.run_dir / "tb"))
        self.bar = tqdm(total=total, initial=start, disable=not show, desc=self.run_dir.name,
                        unit="step", smoothing=0.05)
        self.window = window
        self.recent_reward, self.recent = _last_rows(self.run_dir / "progress.csv", window)

    def wall_s(self) -> float:
        """Training wall time in seconds, including what earlier sessions of a resumed run took.

        Returns:
            ``wall_offset`` plus the seconds since this log was opened.
        """
        return self.offset + time.perf_counter() - self.t0

    def episode(self, env_steps: int, reward: float, vdm2c: float) -> None:
        """Log a finished episode: a ``progress.csv`` row, and the TensorBoard scalars where
        enabled.

        Args:
            env_steps: The run's environment control steps when it ended.
            reward: The episode's return.
            vdm2c: The episode's mean VDM2C (0..1).
        """
        self.csv.writerow([env_steps, f"{self.wall_s():.2f}", f"{reward:.5f}", f"{vdm2c:.5f}"])
        self.recent = (self.recent + [float(vdm2c)])[-self.window:]
        self.recent_reward = (self.recent_reward + [float(reward)])[-self.window:]
        if self.tb is not None:
            self.tb.add_scalar("rollout/episode_vdm2c", vdm2c, env_steps)
            self.tb.add_scalar("rollout/episode_reward", reward, env_steps)

    def episodes(self, env_steps: int, finished) -> None:
        """Log several finished episodes with `episode`.

        Args:
            env_steps: The run's environment control steps when they ended.
            finished: (return, mean VDM2C) of each episode that ended at ``env_steps``.
        """
        for ret, vdm in finished:
            self.episode(env_steps, ret, vdm)

    def update(self, steps: int, scalars: dict | None = None) -> None:
        """Advance the bar and log scalars to TensorBoard where enabled.

        Args:
            steps: The run's control steps so far; the bar moves to it.
            scalars: {TensorBoard tag: value} to log at ``steps``; None: none.
        """
        if self.tb is not None:
            for k, v in (scalars or {}).items():
                self.tb.add_scalar(k, v, steps)
        self.bar.update(steps - self.bar.n)
        if self.recent:
            self.bar.set_postfix(ep_rew=f"{np.mean(self.recent_reward):.2f}",
                                 vdm2c=f"{np.mean(self.recent):.3f}", refresh=False)

    def flush(self) -> None:
        """Flush the rows to the file and fsync it (a checkpoint's rows survive a crash)."""
        self.csv_file.flush()
        os.fsync(self.csv_file.fileno())

    def close(self) -> None:
        """Close the CSV file, TensorBoard writer and bar; the run folder can be logged to again."""
        if _OPEN.get(self.run_dir.resolve()) is self:
            del _OPEN[self.run_dir.resolve()]
        self.csv_file.close()
        if self.tb is not None:
            self.tb.close()
        self.bar.close()


VALIDATION_COLUMNS = ("env_steps", "val_vdm2c")


def append_validation(run_dir: Path, env_steps: int, vdm2c: float) -> None:
    """Append one best-checkpoint check to ``<run_dir>/validation.csv`` (columns ``env_steps``,
    ``val_vdm2c``; the header on a new file). Every trainer writes it; the marl-eval export
    reads it as the run's learning curve (`amot_mj.report.export`).

    Args:
        run_dir: The run folder.
        env_steps: The run's environment control steps so far, demonstrations included.
        vdm2c: The mean VDM2C on the validation episodes (the ``val_vdm2c`` column).
    """
    with open(Path(run_dir) / "validation.csv", "a") as f:
        if f.tell() == 0:
            f.write(",".join(VALIDATION_COLUMNS) + "\n")
        f.write(f"{int(env_steps)},{float(vdm2c)!r}\n")
