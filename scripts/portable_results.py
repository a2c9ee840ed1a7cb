#!/usr/bin/env python
"""Rewrite a sweep's copied results so that they hold no machine's paths.

A sweep run from an earlier commit (a frozen worktree) may have written run-folder paths into its
results, such as the trial scores' description of the policy each scored. This rewrites every
JSON file under the given folders in place, each absolute path into the sweep's run folders as
``<runs>/<sweep>/...`` (`amot_mj.report.evaluation.portable_config`); other files and paths stay:

    python scripts/portable_results.py results/table1_v2 results/runs/table1_v2 --sweep table1_v2
"""

from __future__ import annotations

import sys
from dataclasses import dataclass
from pathlib import Path

from amot_mj.cli import arg, parse, run_main


@dataclass
class Args:
    """Rewrite the run-folder paths of every JSON file under the folders."""

    folders: list[str] = arg(help="results or run folders copied from the sweep")
    sweep: str = arg("table1_v2", "the sweep's name (its run folders are <runs>/<sweep>/...)")


def main(argv=None) -> int:
    a = parse(Args, argv)
    from amot_mj.errors import UsageError
    from amot_mj.io import atomic_write_bytes
    from amot_mj.report.evaluation import portable_config

    changed = 0
    for folder in map(Path, a.folders):
        if not folder.is_dir():
            raise UsageError(f"{folder} is not a folder")
        for f in sorted(folder.rglob("*.json")):
            data = f.read_bytes()
            new = portable_config(data, a.sweep)
            if new != data:
                atomic_write_bytes(f, new)
                changed += 1
    print(f"rewrote {changed} JSON file{'s' if changed != 1 else ''}")
    return 0


if __name__ == "__main__":
    sys.exit(run_main(main))
