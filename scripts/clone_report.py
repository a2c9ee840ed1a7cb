#!/usr/bin/env python
"""Each clone's score before RL beside its teacher's: the ``bc.json`` of every imitating run
under a folder (the executors, ``hrl_bc``'s coordinators, MAPPO + imitation), as one markdown
table (`amot_mj.train.cloning.report_table`).

    python scripts/clone_report.py --runs-dir runs/table1 --out results/table1/before_rl.md
"""

from __future__ import annotations

import sys
from dataclasses import dataclass
from pathlib import Path

from amot_mj.cli import arg, check_out, parse, run_main
from amot_mj.errors import UsageError


@dataclass
class Args:
    """Tabulate the before-RL report of every cloning run under a folder."""

    runs_dir: str = arg("runs", "a run folder or a folder of them (searched at any depth)")
    out: str | None = arg(None, "also write the table here (.md), or every record (.json)")


def main(argv=None) -> str:
    a = parse(Args, argv)
    from amot_mj.train.cloning import read_records, report_table

    root = Path(a.runs_dir)
    if not root.is_dir():
        raise UsageError(f"--runs-dir {root} is not a folder; give a folder of run folders")
    if a.out is not None:
        check_out("out", a.out, (".md", ".json"))
    records = read_records(root)
    if not records:
        raise UsageError(f"--runs-dir {root}: no bc.json under it (no run there imitates)")
    table = report_table(records)
    print(table)
    if a.out is not None:
        from amot_mj.io import atomic_write_json, atomic_write_text

        if a.out.endswith(".json"):
            atomic_write_json(Path(a.out), records)
        else:
            atomic_write_text(Path(a.out), table + "\n")
    return table


if __name__ == "__main__":
    sys.exit(run_main(main))
