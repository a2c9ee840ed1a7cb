"""Run a sweep (every training of a comparison) on Ray, then evaluate, tabulate and plot.

    python scripts/sweep.py sweeps/smoke.yaml                       # local Ray, this machine
    python scripts/sweep.py sweeps/table1.yaml --address auto       # an existing Ray cluster

Finished trainings are skipped (nothing retrained, no checkpoint rewritten); interrupted ones
continue with --resume. See amot_mj/sweep.py for the file format.
"""

from __future__ import annotations

import sys
import time
from dataclasses import dataclass

from amot_mj.cli import arg, parse, run_main


@dataclass
class Args:
    """Run the trainings of SWEEP.yaml on Ray, then write its tables and figure."""

    sweep: str = arg(help="the sweep file (sweeps/*.yaml)")
    runs: str = arg("runs", "where run folders live (<runs>/<sweep name>/seed<s>/...)")
    results: str | None = arg(None, "where tables, figure and evaluation JSON go "
                                    "(default results/<sweep name>)")
    address: str | None = arg(None, "Ray cluster address (default: start Ray on this machine)")
    max_parallel: int | None = arg(None, "trainings at once on this machine (default: its cores)")
    train: bool = arg(True, "run the trainings (--no-train: only evaluate and report)")
    report: bool = arg(True, "evaluate, tabulate and plot at the end")
    split: str = arg("test", "the report's split: test (freezes the protocol, then evaluates the "
                     "test split once; Table I) or evaluation (the development split only)")


def main(argv=None) -> int:
    """Run ``amot-mj sweep`` with ``argv`` (default: the command line)."""
    a = parse(Args, argv)
    from amot_mj.report import report
    from amot_mj.sweep import load_sweep, run_sweep, write_manifest

    if a.split not in ("test", "evaluation"):
        from amot_mj.errors import UsageError

        raise UsageError(f"--split {a.split!r} is not test or evaluation")
    spec = load_sweep(a.sweep)
    results = a.results or f"results/{spec['name']}"
    t0 = time.perf_counter()
    if a.train:
        run_sweep(spec, a.runs, a.address, a.max_parallel, results_dir=results)
    write_manifest(spec, a.runs, f"{results}/manifest.json", results)
    print(f"trainings: {time.perf_counter() - t0:.0f} s", flush=True)
    from amot_mj.report import copy_progress

    copied = copy_progress(spec, a.runs, results)  # also mid-sweep: what has finished so far
    print(f"copied {copied} progress/summary files to {results}/progress/", flush=True)
    if a.report:
        print(report(spec, a.runs, results, sweep_file=a.sweep, split=a.split))
        print(f"wrote {results}/table1.md, table1.json, fig5.png, profile.png, marl_eval.json, "
              f"shipped_seeds.json "
              f"({time.perf_counter() - t0:.0f} s in all)")
    return 0


if __name__ == "__main__":
    sys.exit(run_main(main))
