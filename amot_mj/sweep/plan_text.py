"""What a sweep will train, before anything runs (``amot-mj sweep SWEEP.yaml --plan``): the
search's trainings, the confirmation's count, and the main trainings with each method's budget in
environment control steps (demonstrations counted), so that a sweep is planned before it starts.
"""

from __future__ import annotations

import tempfile
from collections import Counter

from amot_mj.sweep.schema import SweepSpec
from amot_mj.text import plural


def plan_lines(spec: SweepSpec) -> list[str]:
    """The plan of ``spec``, one line each: the search's trainings by kind, the confirmation's
    count, the main trainings by method with the budget of each run, and their total.

    Args:
        spec: The sweep, as `amot_mj.sweep.load_sweep` returns it.

    Returns:
        The lines (nothing is trained and no folder is written).
    """
    from amot_mj.sweep.jobs import plan
    from amot_mj.sweep.search_spec import confirm_of
    from amot_mj.sweep.trials import search_jobs

    lines = [f"sweep {spec.name} (protocol {spec.protocol}): {plural(len(spec.seeds), 'training seed')}"
             f" {spec.seeds}, presets {spec.presets}"]
    with tempfile.TemporaryDirectory(prefix="amot-plan-") as root:
        choice = None
        if spec.search:
            jobs = search_jobs(spec, root)
            kinds = Counter(j.method or j.trainer for j in jobs)
            lines.append("search: " + ", ".join(f"{plural(n, k + ' training')}"
                                                for k, n in kinds.items()))
            c = confirm_of(spec)
            if c is not None:
                searched = sorted({j.method for j in jobs if j.method})
                lines.append(f"confirmation: {plural(c['top'] * len(searched), 'training')} at the "
                             f"full budget on {c['preset']} with seed {c['seed']}")
            choice = {f"{m}/*": {"trial": None, "args": {}} for m in spec.methods
                      if m not in ("hrl_bc", "mappo_bc")}
        main = plan(spec, root, choice)
    ex = [j for j in main if j.trainer == "executor"]
    lines.append(f"main: {plural(len(ex), 'executor training')}"
                 + (f" (k {spec.executors.k} for every seed)" if spec.executors else ""))
    total = 0
    for m in spec.methods:
        runs = [j for j in main if j.method == m]
        if runs:
            total += sum(j.budget for j in runs)
            lines.append(f"  {m}: {plural(len(runs), 'run')} of "
                         f"{plural(runs[0].budget, 'control step', fmt=',')}")
    lines.append(f"main budgets together: {plural(total, 'control step', fmt=',')} (each run's "
                 "demonstrations and "
                 "a hierarchy's executors counted)")
    if spec.table is not None:
        cols = spec.table.columns
        lines.append(f"report: one table over {plural(len(cols), 'column')} "
                     f"({', '.join(c.name for c in cols)}) on the protocol's test split")
    return lines
