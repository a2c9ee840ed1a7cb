"""The run plumbing under every trainer: run folders (`amot_mj.runtime.run_folders`), the progress log
(`amot_mj.runtime.progress`), checkpoints (`checkpoints`) and worker processes with their pipes
(`workers`). It imports no environment, policy or trainer; its names load on first use (PEP 562),
so the run-folder checks that come before a training need no torch."""

import importlib

_LAZY = {"checkpoint_errors": "checkpoints", "save_checkpoint": "checkpoints",
         "start_run": "checkpoints", "ProgressLog": "progress", "RunExistsError": "run_folders",
         "RunMismatchError": "run_folders", "prepare_run": "run_folders",
         "read_latest": "run_folders"}

__all__ = ["ProgressLog", "RunExistsError", "RunMismatchError", "checkpoint_errors",
           "prepare_run", "read_latest", "save_checkpoint", "start_run"]


def __getattr__(name: str):
    if name in _LAZY:
        return getattr(importlib.import_module(f"amot_mj.runtime.{_LAZY[name]}"), name)
    raise AttributeError(f"module 'amot_mj.runtime' has no attribute {name!r}")


def __dir__():
    return sorted(set(globals()) | set(_LAZY))
