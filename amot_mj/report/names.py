"""The report's names: the methods' display names and order (from `amot_mj.policies.names`),
the untrained rows, the split folders, and where a method's run folder lives (`run_folder`)."""

from __future__ import annotations

from pathlib import Path

from amot_mj.policies.diagnostic import SCRIPTED
from amot_mj.policies.names import NAMES, ORDER

__all__ = ["NAMES", "ORDER", "RUN_NAMES", "SPLIT_DIRS", "UNTRAINED", "eval_file",
           "run_folder"]

# Diagnostic rows (`amot_mj.policies.diagnostic.DIAGNOSTICS`): where a remaining gap of the
# hierarchy lies. hrl-oracle-assign runs each training seed's executors; the scripted ones need
# no training.
UNTRAINED = ("greedy", "scripted", "oracle", *SCRIPTED)
SPLIT_DIRS = {"test": "test", "test2": "test2", "test3": "test3", "evaluation": "eval", "validation": "val",
              "selection": "sel"}
RUN_NAMES = {"hrl": "coordinator_{p}", "hrl_bc": "coordinator_bc_{p}",
             "hrl-oracle-assign": "executors"}


def run_folder(runs_root: Path, method: str, preset: str, seed: int) -> Path:
    """The run folder of ``method`` on ``preset`` for training seed ``seed`` under ``runs_root``.

    Args:
        runs_root: A sweep's run folders (``<runs>/<sweep>``) or their copies
            (``<results>/progress``).
        method: A method of the report (`ORDER`); ``"hrl-oracle-assign"`` names the seed's
            executors folder.
        preset: The preset.
        seed: The training seed.

    Returns:
        ``<runs_root>/seed<seed>/<run name>``: ``coordinator_<preset>``,
        ``coordinator_bc_<preset>``, ``executors``, or ``<method>_<preset>``.
    """
    name = RUN_NAMES.get(method, method + "_{p}").format(p=preset)
    return Path(runs_root) / f"seed{seed}" / name


def eval_file(results_dir, split: str, method: str, preset: str, seed) -> Path:
    """Where a report keeps the evaluation of ``method`` on ``preset`` (training seed ``seed``, or
    None for an untrained row) on ``split``:
    ``<results>/<split dir>/<method>_<preset>[_seed<k>].json``."""
    tag = f"{method}_{preset}" + ("" if seed is None else f"_seed{seed}")
    return Path(results_dir) / SPLIT_DIRS[split] / f"{tag}.json"


def _keys(method: str, preset: str, seeds) -> list[tuple]:
    return [(method, preset, None)] if method in UNTRAINED else [(method, preset, s) for s in seeds]
