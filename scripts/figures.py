#!/usr/bin/env python
"""Redraw a sweep's Fig. 5 analogue and its performance profile from its results folder alone.

The report draws both at the end of a sweep; this draws them again from what the report left in
``results/<sweep>/`` (the runs' ``progress/`` and the evaluation JSON), with no run folder, no Ray
and no evaluation: after a change to the figures, the committed results are redrawn so.

    python scripts/figures.py sweeps/table1.yaml
    python scripts/figures.py sweeps/occluders.yaml --results results/occluders_timed

The profile is drawn where the results hold a test split (``test/``) with the Oracle's rows.
"""

from __future__ import annotations

import sys
from dataclasses import dataclass
from pathlib import Path

from amot_mj.cli import arg, parse, run_main


@dataclass
class Args:
    """Redraw fig5.png and profile.png of a sweep from its committed results."""

    sweep: str = arg(help="the sweep file (sweeps/*.yaml)")
    results: str | None = arg(None, "the sweep's results folder (default: results/<sweep name>)")


def main(argv=None) -> int:
    a = parse(Args, argv)
    from amot_mj.errors import UsageError
    from amot_mj.io import read_json
    from amot_mj.policies.diagnostic import DIAGNOSTICS
    from amot_mj.report import figure, profile
    from amot_mj.report.names import _keys, eval_file
    from amot_mj.sweep import load_sweep

    spec = load_sweep(a.sweep)
    res = Path(a.results or f"results/{spec.name}")
    if not (res / "progress").is_dir():
        raise UsageError(f"{res}/progress/ does not exist: run the sweep's report first "
                         f"(amot-mj sweep {a.sweep} --no-train)")
    print(f"wrote {figure(spec, res)}")
    evals = {}
    for p in spec.presets:
        for m in (*spec.methods, "greedy", "scripted", "oracle"):
            for key in _keys(m, p, spec.seeds):
                f = eval_file(res, "test", *key)
                if m not in DIAGNOSTICS and f.is_file():
                    evals[key] = read_json(f, "evaluation", ("vdm2c",))
    out = profile(spec, evals, res / "profile.png", "test") if evals else None
    print(f"wrote {out}" if out else f"no profile: {res} holds no test split with the Oracle")
    return 0


if __name__ == "__main__":
    sys.exit(run_main(main))
