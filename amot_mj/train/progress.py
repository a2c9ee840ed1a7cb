"""The one progress logger of every trainer: progress.csv, a tqdm bar, optional TensorBoard.

``progress.csv`` has one row per finished training episode: ``env_steps`` (environment control
steps so far), ``wall_s`` (training wall time, carried over on resume), ``episode_reward`` and
``episode_vdm2c`` (the episode's mean VDM2C). `scripts/plot_curves.py` reads it.
"""

from __future__ import annotations

import csv
import time
from pathlib import Path

import numpy as np
from tqdm.auto import tqdm

COLUMNS = ("env_steps", "wall_s", "episode_reward", "episode_vdm2c")


class ProgressLog:
    """Append-only progress of one run. ``tensorboard=False`` where the trainer logs TensorBoard
    itself (SB3); otherwise episode and update scalars go to ``<run_dir>/tb``."""

    def __init__(self, run_dir: Path, total: int, start: int = 0, wall_offset: float = 0.0,
                 show: bool = True, tensorboard: bool = True, window: int = 20):
        self.run_dir = Path(run_dir)
        self.t0, self.offset = time.perf_counter(), float(wall_offset)
        self.csv_file = open(self.run_dir / "progress.csv", "a", newline="")  # noqa: SIM115
        self.csv = csv.writer(self.csv_file)
        if self.csv_file.tell() == 0:
            self.csv.writerow(COLUMNS)
        self.tb = None
        if tensorboard:
            from torch.utils.tensorboard import SummaryWriter

            self.tb = SummaryWriter(str(self.run_dir / "tb"))
        self.bar = tqdm(total=total, initial=start, disable=not show, desc=self.run_dir.name,
                        unit="step", smoothing=0.05)
        self.window = window
        self.recent_reward: list[float] = []
        self.recent: list[float] = []  # recent episode VDM2C

    def wall_s(self) -> float:
        return self.offset + time.perf_counter() - self.t0

    def episode(self, env_steps: int, reward: float, vdm2c: float) -> None:
        self.csv.writerow([env_steps, f"{self.wall_s():.2f}", f"{reward:.5f}", f"{vdm2c:.5f}"])
        self.recent = (self.recent + [float(vdm2c)])[-self.window:]
        self.recent_reward = (self.recent_reward + [float(reward)])[-self.window:]
        if self.tb is not None:
            self.tb.add_scalar("rollout/episode_vdm2c", vdm2c, env_steps)
            self.tb.add_scalar("rollout/episode_reward", reward, env_steps)

    def episodes(self, env_steps: int, finished) -> None:
        """``finished``: (return, mean VDM2C) of each episode that ended at ``env_steps``."""
        for ret, vdm in finished:
            self.episode(env_steps, ret, vdm)

    def update(self, steps: int, scalars: dict | None = None) -> None:
        if self.tb is not None:
            for k, v in (scalars or {}).items():
                self.tb.add_scalar(k, v, steps)
        self.bar.update(steps - self.bar.n)
        if self.recent:
            self.bar.set_postfix(ep_rew=f"{np.mean(self.recent_reward):.2f}",
                                 vdm2c=f"{np.mean(self.recent):.3f}", refresh=False)

    def flush(self) -> None:
        self.csv_file.flush()

    def close(self) -> None:
        self.csv_file.close()
        if self.tb is not None:
            self.tb.close()
        self.bar.close()
