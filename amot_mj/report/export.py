"""The marl-eval export (``<results>/marl_eval.json``): every run's learning curve and its
evaluation, its steps counted in its whole budget.

A run's whole budget is every environment control step its method spent, demonstrations
included, read from the run folders' ``summary.json`` (copied under ``<results>/progress/``):
a hierarchy's (``hrl``, ``hrl_bc``) is its seed's executors' steps (every k, demonstrations
included) plus its coordinator's (decisions x ``coordinator_period``, its demonstration
decisions included); a MARL run's is its own (``mappo_bc``'s cloned steps included). Every
best-checkpoint check in the run's ``validation.csv`` is a step: ``step_count`` its control
steps so far in that budget (a coordinator's check after its executors' steps), the metric its
mean validation VDM2C (one value). Where the last check is not at the whole budget (a run
without ``validation.csv``, such as Table I v1's coordinators), one more step at the budget
holds the reported split's per-episode scores. ``absolute_metrics``: the reported split's
per-episode scores of the run's best checkpoint. The untrained rows have one step at 0.
"""

from __future__ import annotations

import csv
from pathlib import Path

from amot_mj.errors import FileFormatError
from amot_mj.io import read_json
from amot_mj.report.names import run_folder


def _env_steps(summary: Path) -> int:
    """A run's environment control steps (demonstrations included) from its summary.json."""
    d = read_json(summary, "run summary", ("num_timesteps",))
    return int(d.get("env_steps", d["num_timesteps"]))


def run_budget(progress_dir, method: str, preset: str, seed: int) -> tuple[int, int] | None:
    """(steps before the run's own training, whole budget) in control steps of (method, preset,
    seed) from the summaries under ``progress_dir``: a hierarchy's executors' steps come first.
    None when the run's summary is missing."""
    own = run_folder(Path(progress_dir), method, preset, seed) / "summary.json"
    if not own.is_file():
        return None
    before = 0
    if method in ("hrl", "hrl_bc"):
        ex = run_folder(Path(progress_dir), "hrl-oracle-assign", preset, seed)
        found = sorted(ex.glob("k*/summary.json"))
        if not found:
            raise FileFormatError(f"{ex} holds no executor summary.json: a hierarchy's budget "
                                  "counts its executors' steps; copy the run folders again "
                                  "(amot-mj sweep --no-train copies them)")
        before = sum(_env_steps(f) for f in found)
    return before, before + _env_steps(own)


def validation_curve(run_dir: Path) -> list[tuple[int, float]]:
    """[(control steps, mean validation VDM2C)] of a run's ``validation.csv``, by steps (a step
    repeated after a resume: its last row); empty without the file."""
    f = Path(run_dir) / "validation.csv"
    if not f.is_file():
        return []
    rows = {}
    with open(f, newline="") as fh:
        for r in csv.DictReader(fh):
            try:
                rows[int(float(r["env_steps"]))] = float(r["val_vdm2c"])
            except (KeyError, TypeError, ValueError):
                raise FileFormatError(f"{f}: a row {r} lacks env_steps,val_vdm2c numbers; "
                                      "delete the file's bad rows") from None
    return sorted(rows.items())


def marl_eval_export(evals: dict, progress_dir, env_name: str = "amot_mj",
                     metric: str = "vdm2c") -> dict:
    """The marl-eval export of ``evals``, its steps counted as the module says.

    Args:
        evals: {(method, preset, training seed or None): evaluation result}, as
            `amot_mj.report.evaluate_runs` returns them.
        progress_dir: The copied run files (``<results>/progress``): the summaries that give
            each run's budget and the ``validation.csv`` that gives its curve.
        env_name: The export's top-level environment name.
        metric: The per-episode metric of the evaluation results to export.

    Returns:
        {env: {preset: {method: {"run_<seed>": {"step_<i>": {"step_count": n, metric: [...]},
        ..., "absolute_metrics": {metric: [per episode]}}}}}} with the scores x100; an
        untrained row is ``run_0``.

    Raises:
        FileFormatError: A hierarchy's executors have no summary, or a ``validation.csv`` row
            is not numbers.
    """
    out: dict = {env_name: {}}
    for (method, preset, seed), r in sorted(evals.items(), key=lambda kv: str(kv[0])):
        per = [100.0 * float(v) for v in r["per_episode"][metric]]
        steps, budget = [], 0
        if seed is not None:
            known = run_budget(progress_dir, method, preset, seed)
            if known is not None:
                before, budget = known
                run = run_folder(Path(progress_dir), method, preset, seed)
                steps = [(before + n, [100.0 * v]) for n, v in validation_curve(run)]
        if not steps or steps[-1][0] != budget:
            steps.append((budget, per))
        run_rec = {f"step_{i}": {"step_count": int(n), metric: vals}
                   for i, (n, vals) in enumerate(steps)}
        run_rec["absolute_metrics"] = {metric: per}
        out[env_name].setdefault(preset, {}).setdefault(method, {})[
            f"run_{0 if seed is None else seed}"] = run_rec
    return out
