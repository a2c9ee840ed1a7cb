"""Run folders shared by every training script.

``runs/<run_name>/``:

```text
config.json          resolved environment config + training arguments (written once)
tb/                  TensorBoard logs
progress.csv         env_steps, wall_s, episode reward and VDM2C (for the Fig. 5 plot)
checkpoints/latest.*, latest.json   the newest checkpoint and its record, one pair
                                    (`commit_checkpoint`, `resume_checkpoint`), resumable
best/policy.pt, best/policy.json, best/metrics.json   the best policy by periodic evaluation
final/policy.pt, final/policy.json    the policy at the end of training
.lock                the lock of the training writing the folder, with a record of its holder
                     (`amot_mj.locks`; removed when that training ends)
```
"""

from __future__ import annotations

import json
import sys
import zipfile
import zlib
from collections.abc import Callable
from pathlib import Path

from amot_mj.errors import AmotError
from amot_mj.io import (
    atomic_write_json,
    atomic_write_text,
    commit_staged,
    read_json,
    sha256_file,
    staged_path,
    write_staged,
)

__all__ = ["RunExistsError", "RunMismatchError", "atomic_write_text", "check_run_start",
           "check_total", "executor_stems",
           "commit_checkpoint", "prepare_run", "read_latest", "resume_checkpoint"]


class RunMismatchError(AmotError, ValueError):
    """A resumed run or a loaded checkpoint disagrees with what was asked for."""


class RunExistsError(AmotError, FileExistsError):
    """A fresh run would overwrite an existing run folder."""


def read_latest(run_dir: Path) -> dict | None:
    """The run's checkpoint record, ``checkpoints/latest.json``.

    Args:
        run_dir: The run folder.

    Returns:
        The record: ``num_timesteps`` and ``wall_s`` (non-negative numbers), and where written
        ``checkpoint`` (its file name), ``sha256``, ``progress_bytes`` and ``total_steps``; None
        when the folder has no record.

    Raises:
        FileFormatError: The record cannot be read or lacks a key.
        RunMismatchError: A field holds a negative or non-numeric value.
    """
    f = Path(run_dir) / "checkpoints" / "latest.json"
    if not f.is_file():
        return None
    d = read_json(f, "checkpoint record", ("num_timesteps", "wall_s"),
                  "delete the checkpoints/ folder to restart the run")
    if not all(isinstance(d[k], (int, float)) and not isinstance(d[k], bool) and d[k] >= 0
               for k in ("num_timesteps", "wall_s")):
        raise RunMismatchError(f"checkpoint record {f}: num_timesteps and wall_s must be "
                               "non-negative numbers; delete the checkpoints/ folder to restart "
                               "the run")
    for k in ("progress_bytes", "total_steps"):
        if k in d and (isinstance(d[k], bool) or not isinstance(d[k], int) or d[k] < 0):
            raise RunMismatchError(f"checkpoint record {f}: {k} must be a non-negative integer; "
                                   "delete the checkpoints/ folder to restart the run")
    return d


OPEN_LOGS: dict = {}  # the open progress log (`amot_mj.runtime.progress.ProgressLog`) of each run


def sync_progress(run_dir: Path) -> tuple[int, int] | None:
    """Flush and fsync the open progress log of ``run_dir``: (its size in bytes, the run's total
    steps), or None when no log is open there."""
    log = OPEN_LOGS.get(Path(run_dir).resolve())
    if log is None:
        return None
    log.flush()
    return log.csv_file.tell(), log.total


def commit_checkpoint(run_dir: Path, name: str, write: Callable[[Path], object], steps: int,
                      wall_s: float) -> Path:
    """Save ``checkpoints/<name>`` and ``checkpoints/latest.json`` as one pair.

    The progress log is flushed and fsynced first (its size goes in the record, so a resumed
    run drops the rows written after the checkpoint); the checkpoint is staged, the record
    written with its SHA-256, then the staged file renamed into place. A kill at any moment
    leaves the old pair, or a record whose staged checkpoint `resume_checkpoint` renames into
    place (its digest proves it is the one the record describes).

    Args:
        run_dir: The run folder.
        name: The checkpoint's file name under ``checkpoints/`` (``latest.zip``,
            ``latest.pt``).
        write: Called with a temporary path, which it fills with the checkpoint.
        steps: The training's counted steps so far (the record's ``num_timesteps``).
        wall_s: The training's wall seconds so far, earlier sessions included.

    Returns:
        The path of the committed checkpoint, ``<run_dir>/checkpoints/<name>``.
    """
    ck = Path(run_dir) / "checkpoints" / name
    log = sync_progress(run_dir)
    staged = write_staged(ck, write)
    record = {"num_timesteps": int(steps), "wall_s": float(wall_s), "checkpoint": name,
              "sha256": sha256_file(staged)}
    if log is not None:
        record.update(progress_bytes=log[0], total_steps=int(log[1]))
    atomic_write_json(ck.parent / "latest.json", record)
    return commit_staged(ck)


def _pair_error(run_dir: Path, ck: Path, rec: Path, what: str) -> RunMismatchError:
    return RunMismatchError(
        f"--resume: checkpoint {ck} and its record {rec} {what}; the run cannot continue from "
        f"them. Restore both from a copy, or start the run again: delete {Path(run_dir)} (or pick "
        "another --run-name) and run without --resume")


def resume_checkpoint(run_dir: Path, name: str) -> Path | None:
    """The checkpoint to resume, read with its record as one pair: both present and agreeing
    (the record's SHA-256 is the checkpoint's), or neither (nothing was checkpointed).

    A staged checkpoint that the record describes is renamed into place (a commit killed
    before its rename), and one that it does not describe is deleted.

    Args:
        run_dir: The run folder.
        name: The checkpoint's file name under ``checkpoints/`` (``latest.zip``,
            ``latest.pt``).

    Returns:
        The checkpoint's path, or None where nothing was checkpointed (a note on stderr says
        the run starts from step 0).

    Raises:
        RunMismatchError: One of the pair without the other, or a checkpoint that holds
            another step than its record; the message names both files and the fix.
    """
    run_dir = Path(run_dir)
    ck = run_dir / "checkpoints" / name
    rec_file = ck.parent / "latest.json"
    staged = staged_path(ck)
    if not rec_file.is_file():
        if ck.is_file():
            raise _pair_error(run_dir, ck, rec_file, "disagree: the record is missing")
        if staged.is_file():
            staged.unlink()  # a first checkpoint killed before its record: never committed
        print(f"note: --resume: {run_dir} has no checkpoint yet; it starts from step 0",
              file=sys.stderr)
        return None
    rec = read_latest(run_dir)
    digest = rec.get("sha256")
    if digest is None:  # a record of an older amot_mj: no digest to compare
        if not ck.is_file():
            raise _pair_error(run_dir, ck, rec_file, "disagree: the checkpoint is missing")
        return ck
    if ck.is_file() and sha256_file(ck) == digest:
        if staged.is_file():
            staged.unlink()  # a newer checkpoint killed before its record: never committed
        return ck
    if staged.is_file() and sha256_file(staged) == digest:
        commit_staged(ck)  # killed between the record and the rename: finish the commit
        return ck
    if not ck.is_file():
        raise _pair_error(run_dir, ck, rec_file, "disagree: the checkpoint is missing")
    steps = _checkpoint_steps(ck)
    if steps is None or steps == rec["num_timesteps"]:
        return ck  # the same step (a damaged file: its loader names what is wrong with it)
    raise _pair_error(run_dir, ck, rec_file, f"disagree: the checkpoint holds step {steps}, the "
                      f"record step {rec['num_timesteps']}")


def _checkpoint_steps(ck: Path) -> int | None:
    """The step a checkpoint holds (MARL ``.pt``: ``steps``; SB3 ``.zip``: its data's
    ``num_timesteps``), or None where the file cannot tell."""
    from amot_mj.errors import FileFormatError
    from amot_mj.io import load_weights, parse_json

    try:
        if ck.suffix == ".zip":
            with zipfile.ZipFile(ck) as z:
                if z.getinfo("data").file_size > 2 ** 26:
                    return None
                steps = parse_json(z.read("data").decode()).get("num_timesteps")
        else:
            from amot_mj.weights import read_state_arrays

            try:  # read without torch where the file allows (a refusal needs no torch)
                steps = read_state_arrays(ck).get("steps")
            except FileFormatError:
                steps = load_weights(ck).get("steps")
    except (FileFormatError, KeyError, OSError, ValueError, zipfile.BadZipFile, AttributeError,
            zlib.error, UnicodeDecodeError):
        return None
    return steps if isinstance(steps, int) and not isinstance(steps, bool) else None


def check_total(run_dir: Path, total_steps: int) -> None:
    """A resumed run keeps the ``--total-steps`` of its checkpoint record (where it holds one).

    Args:
        run_dir: The run folder being resumed.
        total_steps: The budget asked for now.

    Raises:
        RunMismatchError: The checkpoint record holds another ``total_steps``.
    """
    f = Path(run_dir) / "checkpoints" / "latest.json"
    if not f.is_file():
        return
    saved = read_latest(run_dir).get("total_steps")
    if saved is not None and saved != total_steps:
        raise RunMismatchError(f"--resume: {Path(run_dir)} was started with --total-steps "
                               f"{saved} (checkpoint record {f}), not {total_steps}; resume with "
                               f"--total-steps {saved}, or start a new run with another "
                               "--run-name")


def _without_new_defaults(saved: dict, meta: dict) -> dict:
    """``meta`` less the config fields that a run saved before they existed, where they hold
    their default value: such a field cannot have changed the run, so it does not block
    resuming it."""
    from amot_mj.config import Config

    cfg, old = meta.get("config"), saved.get("config")
    if not isinstance(cfg, dict) or not isinstance(old, dict):
        return meta
    defaults = json.loads(json.dumps(Config().to_dict()))
    new = {k for k in cfg if k not in old and k in defaults and cfg[k] == defaults[k]}
    return {**meta, "config": {k: v for k, v in cfg.items() if k not in new}} if new else meta


CLONING_ONLY = ("bc_epochs", "bc_patience", "bc_eval_episodes")  # the cloning phase's alone


def _without_cloning_settings(saved: dict, meta: dict) -> dict:
    """``meta`` with the settings of the cloning phase alone (`CLONING_ONLY`, in ``hyper`` or
    ``hp``) as ``saved`` holds them: a resume never repeats the cloning, so they cannot change
    the rest of the run and do not block resuming it."""
    out = dict(meta)
    for section in ("hyper", "hp"):
        old, new = saved.get(section), meta.get(section)
        if isinstance(old, dict) and isinstance(new, dict):
            kept = {k: v for k, v in new.items() if k not in CLONING_ONLY}
            out[section] = {**kept, **{k: old[k] for k in CLONING_ONLY if k in old}}
    return out


def prepare_run(run_dir: Path, meta: dict, resume: bool,
                checkpoint: str = "latest.zip") -> Path | None:
    """Create the run folder or check it for resuming.

    A fresh run writes ``meta`` to ``config.json`` and refuses to overwrite an existing one; a
    resumed run must match the saved ``config.json`` (its ``total_steps`` aside; config fields
    newer than the run, at their defaults, aside too; and the settings of the cloning phase
    alone, `CLONING_ONLY`, which a resume never repeats).

    Args:
        run_dir: The run folder.
        meta: What defines the run: its config and training arguments (JSON-serialisable).
        resume: Whether to resume the run (``--resume``).
        checkpoint: The checkpoint's file name under ``checkpoints/``.

    Returns:
        The checkpoint to resume (`resume_checkpoint`), or None for a fresh run or a resumed
        one with no checkpoint yet.

    Raises:
        RunExistsError: A fresh run over an existing ``config.json``.
        RunMismatchError: A resumed run without ``config.json``, with other settings, or with
            a checkpoint pair that disagrees.
    """
    run_dir = Path(run_dir)
    cfg_file = run_dir / "config.json"
    check_run_start(run_dir, resume)
    if resume:
        saved = read_json(cfg_file, "run config", (), "start a new run with another --run-name")
        meta = json.loads(json.dumps(meta))  # tuples -> lists, as saved
        meta = _without_cloning_settings(saved, _without_new_defaults(saved, meta))
        diff = {k: (saved.get(k), meta.get(k)) for k in set(saved) | set(meta)
                if k not in ("total_steps",) and saved.get(k) != meta.get(k)}
        if diff:
            raise RunMismatchError(f"--resume: {run_dir} was started with other settings "
                                   f"(saved, asked): {diff}; resume with the same arguments")
        return resume_checkpoint(run_dir, checkpoint)
    atomic_write_json(cfg_file, meta, sort_keys=True)
    return None


def check_run_start(run_dir: Path, resume: bool) -> None:
    """What `prepare_run` refuses from the folder alone, so that a trainer says it before it
    builds anything.

    Args:
        run_dir: The run folder.
        resume: Whether the run is to be resumed (``--resume``).

    Raises:
        RunExistsError: A fresh run over an existing run (its ``config.json``).
        RunMismatchError: ``--resume`` of a folder that holds no ``config.json``.
    """
    cfg_file = Path(run_dir) / "config.json"
    if resume and not cfg_file.is_file():
        raise RunMismatchError(f"--resume: {Path(run_dir)} has no config.json; start it without "
                               "--resume")
    if not resume and cfg_file.exists():
        raise RunExistsError(f"run folder {Path(run_dir)} exists; pass --resume to continue it or "
                             "pick another --run-name")


def executor_stems(folder: Path) -> dict[int, Path]:
    """The executor models of a folder: ``k<k>.pt`` beside its ``.json`` (shipped or
    exported) or ``k<k>/best/policy.pt`` (a training's run folder), for k = 1..10
    (`amot_mj.seeds.MAX_EXECUTOR_K`).

    Args:
        folder: An executors folder.

    Returns:
        {k: the model's path without its suffix} for each k whose ``.pt`` exists, the flat
        ``k<k>`` before ``k<k>/best/policy``.
    """
    from amot_mj.seeds import MAX_EXECUTOR_K

    folder, out = Path(folder), {}
    for k in range(1, MAX_EXECUTOR_K + 1):
        for stem in (folder / f"k{k}", folder / f"k{k}" / "best" / "policy"):
            if stem.with_suffix(".pt").is_file():
                out[k] = stem
                break
    return out
