#!/usr/bin/env python
"""VDM2C against the measured reconstruction RMSE, one point per (method, preset), from
evaluation JSON files (`scripts/evaluate.py --out`, or a sweep's results/<sweep>/eval/*.json).

    python scripts/plot_rmse.py results/table1/eval/*.json --out results/vdm2c_vs_rmse.png
"""

from __future__ import annotations

import sys
from dataclasses import dataclass

from amot_mj.cli import arg, check_out, parse, run_main
from amot_mj.text import plural


@dataclass
class Args:
    """Draw VDM2C against the reconstruction RMSE from evaluation JSON files."""

    inputs: list[str] = arg(help="evaluation JSON files (one result, or {'results': [...]})")
    out: str = arg("results/vdm2c_vs_rmse.png", "the figure to write")


def main(argv=None) -> int:
    a = parse(Args, argv)
    check_out("out", a.out, (".png", ".pdf", ".svg"))
    from amot_mj.io import read_json

    results = []
    for f in a.inputs:
        d = read_json(f, "evaluation result")
        results += d["results"] if "results" in d else [d]
    from amot_mj.report import figure_vdm2c_rmse  # after the inputs are read

    print(f"wrote {figure_vdm2c_rmse(results, a.out)} ({plural(len(results), 'result')})")
    return 0


if __name__ == "__main__":
    sys.exit(run_main(main))
