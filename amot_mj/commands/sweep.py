"""Run a sweep (every training of a comparison) on Ray, then evaluate, tabulate and plot.

    python scripts/sweep.py sweeps/smoke.yaml                       # local Ray, this machine
    python scripts/sweep.py sweeps/table1.yaml --address auto       # an existing Ray cluster
    python scripts/sweep.py sweeps/table1.yaml --address auto --storage s3://bucket/runs

Finished trainings are skipped (nothing retrained, no checkpoint rewritten); interrupted ones
continue with --resume. With --storage, no node needs the repository or a shared folder: the
code goes to the workers as Ray's runtime_env, and each training works in node-local scratch and
uploads its run folder (`amot_mj.cluster`). See amot_mj/sweep/__init__.py for the file format.
"""

from __future__ import annotations

import os
import sys
import time
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, ClassVar

from amot_mj.cli import arg, parse, run_main
from amot_mj.locks import keep, lock_scope
from amot_mj.text import plural

if TYPE_CHECKING:
    from amot_mj.sweep.schema import SweepSpec


@dataclass
class Args:
    """Run the trainings of SWEEP.yaml on Ray, then write its tables and figure."""

    EXAMPLES: ClassVar[tuple[str, ...]] = (
        "amot-mj sweep sweeps/table1.yaml",
        "amot-mj sweep sweeps/table1.yaml --address auto --storage s3://bucket/runs  # a cluster",
        "amot-mj sweep sweeps/generalists.yaml --plan   # what it trains, before it starts",)

    sweep: str = arg(help="the sweep file (sweeps/*.yaml)", path=True)
    runs: str | None = arg(None, "where run folders live, a folder every node sees "
                                 "(<runs>/<sweep name>/seed<s>/...) (default: runs)", path=True)
    storage: str | None = arg(None, "where run folders live for a cluster without a shared "
                                    "folder: a folder or a URI (file://, s3://, gs://); each "
                                    "training works in node-local scratch and uploads there",
                            path=True)
    scratch: str | None = arg(None, "with --storage: each node's scratch folder (default: its "
                                    "temporary folder, or $AMOT_MJ_SCRATCH)", path=True)
    upload_every: float = arg(30.0, "with --storage: seconds between a training's uploads of "
                                    "its newest checkpoint")
    results: str | None = arg(None, "where tables, figure and evaluation JSON go "
                                    "(default: results/<sweep name>)", path=True)
    address: str | None = arg(None, "Ray cluster address (default: start Ray on this machine)")
    max_parallel: int | None = arg(None, "trainings at once on this machine (default: its cores)")
    train: bool = arg(True, "run the trainings (--no-train: only evaluate and report)")
    report: bool = arg(True, "evaluate, tabulate and plot at the end")
    split: str = arg("test", "the report's split: test (freezes the protocol, then evaluates the "
                     "test split once; Table I) or evaluation (the development split only)",
                     choices=("test", "evaluation"))
    plan: bool = arg(False, "print what the sweep trains (the search, the confirmation, the main "
                            "runs and their budgets) and exit, starting nothing")


@lock_scope
def main(argv=None) -> int:
    """Run ``amot-mj sweep`` with ``argv`` (default: the command line)."""
    a = parse(Args, argv)
    from amot_mj.cluster.run_store import Runs, check_runs_place, driver_lease
    from amot_mj.errors import UsageError
    from amot_mj.sweep.load import load_sweep

    if a.split not in ("test", "evaluation"):
        raise UsageError(f"--split {a.split!r} is not test or evaluation")
    if a.max_parallel is not None and a.max_parallel < 1:
        raise UsageError(f"--max-parallel {a.max_parallel} must be >= 1 (trainings at once); "
                         "leave it out for one per core")
    spec = load_sweep(a.sweep)  # the whole file is checked before Ray starts
    if a.plan:
        from amot_mj.sweep.plan_text import plan_lines

        print("\n".join(plan_lines(spec)))
        return 0
    from amot_mj.extras import require

    require("cluster", "amot-mj sweep")  # Ray, the storage and the report's statistics
    require("train", "amot-mj sweep (its trainings)")
    runs = Runs.at(a.runs, a.storage, a.scratch, a.upload_every)  # absolute, for every task
    check_runs_place(runs)  # reachable and writable, before Ray starts (a remote one within 5 s)
    runs = keep(driver_lease(runs))  # one driver per storage, until this command ends
    from amot_mj.cluster import check_address, set_defaults
    from amot_mj.report import report
    from amot_mj.sweep import run_sweep, write_manifest

    results = Path(a.results or f"results/{spec.name}")
    results = results if results.is_absolute() else Path(os.getcwd()) / results
    check_address(a.address)
    set_defaults(a.address, a.max_parallel)  # the report's evaluation tasks run there too
    from amot_mj.sweep.manifest import manifest_rows

    done_before = frozenset(r["key"] for r in manifest_rows(spec, runs, results)
                            if r["state"] == "done")
    t0, started = time.perf_counter(), time.time()
    phases: dict = {}  # the wall seconds of the search, its confirmation and the main runs
    if a.train:
        run_sweep(spec, runs, a.address, a.max_parallel, results_dir=results, phases=phases)
    write_manifest(spec, runs, results / "manifest.json", results)
    t_train = time.perf_counter() - t0
    if a.report:
        _check_finished(spec, results)
    print(f"trainings: {t_train:.0f} s", flush=True)
    from amot_mj.report import copy_progress

    copied = copy_progress(spec, runs, results)  # also mid-sweep: what has finished so far
    print(f"copied {copied} progress/summary files to {results}/progress/", flush=True)
    wall = {"trainings": t_train}
    if a.report:
        print(report(spec, runs, results, sweep_file=a.sweep, split=a.split, timing=wall))
        wrote = "table.md, table.json" if spec.table is not None else \
            "table1.md, table1.json, fig5.png, profile.png, marl_eval.json, shipped_seeds.json"
        print(f"wrote {results}/{wrote} (report {time.perf_counter() - t0 - t_train:.0f} s, "
              f"{time.perf_counter() - t0:.0f} s in all)")
    from amot_mj.cluster.session import cluster_cpus
    from amot_mj.sweep.timing import write_timing

    path, line = write_timing(results, wall, cluster_cpus(a.address, a.max_parallel), started,
                              a.train, done_before, phases)
    print(f"timing ({path}): {line}")
    return 0


def _check_finished(spec: SweepSpec, results: Path) -> None:
    """The report evaluates finished trainings only: a partial run's best checkpoint is not the
    one its training would keep."""
    from amot_mj.errors import UsageError
    from amot_mj.io import read_json
    from amot_mj.sweep import read_choice

    rows = read_json(results / "manifest.json", "sweep manifest", ("runs",))["runs"]
    chosen = spec.search is not None and read_choice(spec, results) is not None
    # once the choice is on file, the search is its record: the trials need not be on hand
    left = [f"{r['key']} ({r['state']})" for r in rows if r["state"] != "done"
            and not (chosen and r["key"].startswith("search/"))]
    if spec.search is not None and not chosen:
        left.append("the search's choice, hence every main training")
    if left:
        raise UsageError(f"{plural(len(left), 'training')} of sweep {spec.name} "
                         f"{'is' if len(left) == 1 else 'are'} not finished "
                         f"({', '.join(left[:3])}{', ...' if len(left) > 3 else ''}); run the "
                         "sweep without --no-train to finish them (it resumes), then report")


if __name__ == "__main__":
    sys.exit(run_main(main))
