"""Training checkpoints and run folders: ``checkpoints/latest.{pt,json}``, starting or resuming
a run (`amot_mj.runtime.run_folders.prepare_run`), and one error for a checkpoint that does not fit."""

from __future__ import annotations

import contextlib
from pathlib import Path

import torch

from amot_mj.errors import FileFormatError
from amot_mj.io import first_line, load_weights
from amot_mj.runtime.run_folders import commit_checkpoint, prepare_run

__all__ = ["checkpoint_errors", "save_checkpoint", "start_run"]


def save_checkpoint(run_dir: Path, state: dict, steps: int, wall_s: float) -> None:
    """``checkpoints/latest.pt`` (all training state) and ``latest.json``, one pair, with the
    progress log flushed and fsynced (`amot_mj.runtime.run_folders.commit_checkpoint`).

    Args:
        run_dir: The run folder.
        state: The training state to save (networks, optimisers, counters), as ``torch.save``
            takes it; ``steps`` and ``wall_s`` are added to it.
        steps: The training's steps so far.
        wall_s: The training's wall seconds so far, earlier sessions included.
    """
    commit_checkpoint(run_dir, "latest.pt",
                      lambda tmp: torch.save({**state, "steps": steps, "wall_s": wall_s}, tmp),
                      steps, wall_s)


def start_run(run_dir: Path, meta: dict, resume: bool, required=()) -> dict | None:
    """Create (or check, for --resume) the run folder (`amot_mj.runtime.run_folders.prepare_run`)
    and load the checkpoint to resume.

    Args:
        run_dir: The run folder.
        meta: What defines the run: its config and training arguments.
        resume: Whether to resume the run (``--resume``).
        required: Keys the checkpoint must hold besides ``steps``, ``wall_s`` and
            ``episodes``.

    Returns:
        The state saved by `save_checkpoint`, or None for a fresh run or a resumed one with no
        checkpoint yet.

    Raises:
        RunExistsError: A fresh run over an existing one.
        RunMismatchError: A resumed run that does not match its folder.
        FileFormatError: The checkpoint cannot be loaded or lacks a key.
    """
    latest = prepare_run(run_dir, meta, resume, checkpoint="latest.pt")
    if latest is None:
        return None
    return load_weights(latest, "training checkpoint", ("steps", "wall_s", "episodes", *required),
                        "delete it to restart the run, or restore the previous copy")


@contextlib.contextmanager
def checkpoint_errors(run_dir: Path):
    """Turn a checkpoint that does not fit the networks into one FileFormatError.

    Args:
        run_dir: The run folder, whose ``checkpoints/latest.pt`` the message names.

    Yields:
        Nothing: the body loads the checkpoint into the networks; a ``KeyError``,
        ``RuntimeError``, ``ValueError`` or ``TypeError`` it raises becomes a FileFormatError.
    """
    try:
        yield
    except (KeyError, RuntimeError, ValueError, TypeError) as err:
        path = Path(run_dir) / "checkpoints" / "latest.pt"
        raise FileFormatError(f"training checkpoint {path} does not fit this run "
                               f"({type(err).__name__}: {first_line(err)[:200]}); delete "
                               "it to restart, or resume with the arguments it was made with") \
            from None
