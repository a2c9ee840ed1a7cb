"""The sweep's manifest: what it trained, with each run's budget and wall time."""

from __future__ import annotations

from pathlib import Path

from amot_mj.io import atomic_write_json, read_json
from amot_mj.sweep.choice import read_choice, read_ranking
from amot_mj.sweep.jobs import executor_jobs, job_state, plan, summary_done
from amot_mj.sweep.schema import SweepSpec
from amot_mj.sweep.timing import phase_of
from amot_mj.sweep.trials import confirm_jobs, search_jobs


def write_manifest(spec: SweepSpec, runs_dir, out: str | Path,
                   results_dir: str | Path | None = None) -> Path:
    """What the sweep trained, with each run's budget and wall time (for the README).

    Args:
        spec: The sweep.
        runs_dir: Where the run folders live: a local folder or a `amot_mj.cluster.Runs`.
        out: The JSON file to write (``<results>/manifest.json``).
        results_dir: Where the search's choice and the copied progress files are read
            (default: the folder of ``out``).

    Returns:
        The path written: {``"sweep"``: its name, ``"runs"``: one row per training, as
        `manifest_rows` gives them}.
    """
    return atomic_write_json(out, {"sweep": spec.name,
                                   "runs": manifest_rows(spec, runs_dir, results_dir or
                                                         Path(out).parent)})


def manifest_rows(spec: SweepSpec, runs_dir, results_dir: str | Path) -> list[dict]:
    """One row per training of the sweep (as far as the search's ranking and choice are known):
    its key, run folder, budget, phase (``"search"``, ``"confirmation"`` or ``"main"``), state
    and, once finished, its recorded ``wall_s`` and ``env_steps``."""
    from amot_mj.cluster import Runs

    runs = Runs.coerce(runs_dir)
    root = runs.plan_root()
    store = runs.store()
    rows = []
    choice = read_choice(spec, results_dir)
    ranking = read_ranking(spec, results_dir)
    jobs = executor_jobs(spec, root) + search_jobs(spec, root)
    if ranking is not None:
        jobs += confirm_jobs(spec, root, ranking["ranking"])
    if spec.search is None or choice is not None:
        jobs += [j for j in plan(spec, root, choice) if j.key not in {x.key for x in jobs}]
    for j in jobs:
        rel = f"{runs.rel(j.run_dir)}/summary.json"
        summary = store.read_json(rel, "run summary") if store.is_file(rel) else {}
        state = job_state(j, runs)
        # on record: the search once it is scored (its ranking), the confirmations once chosen
        recorded = choice is not None or (ranking is not None and
                                          not j.key.startswith("search/confirm/"))
        if state != "done" and recorded and j.key.startswith("search/"):
            summary, state = _on_record(Path(results_dir), rel, j.total_steps)
        rows.append({"key": j.key, "run_dir": f"<runs>/{runs.rel(j.run_dir)}",  # no machine's path
                     "total_steps": j.total_steps, "phase": phase_of(j.key),
                     "state": state, "wall_s": summary.get("wall_s"),
                     "env_steps": summary.get("env_steps")})
    return rows


def _on_record(results_dir: Path, rel: str, total_steps: int) -> tuple[dict, str]:
    """A search trial whose run folder is gone once the choice is made: its copied summary under
    ``<results>/progress/`` ('done' with the full budget), else ('new')."""
    f = results_dir / "progress" / rel.split("/", 1)[1]
    try:
        summary = read_json(f, "run summary")
    except ValueError:  # missing or unreadable: the trial is not on record
        return {}, "new"
    return (summary, "done") if summary_done(summary, total_steps) else ({}, "new")
