"""After a sweep: evaluate every training seed, tabulate over seeds, compare paired, plot.

* `evaluate_runs`: each (method, preset, training seed) on a split's seeds, and the untrained
  rows (Greedy, the scripted pair rule, the Oracle) once per preset, cached as JSON under
  ``<results>/test/`` (the test split, Table I), ``<results>/eval/`` (the development
  evaluation split) and ``<results>/val/`` (validation: what to ship); a finished file is never
  recomputed.
* `freeze_protocol`: before the test split is first evaluated, the sweep file's sha256 and the
  code's commit go to ``<results>/protocol.json``; the test split is never evaluated under
  another sweep file.
* `tables`: Table I as the mean +- std over training seeds of each seed's mean; rliable's mean
  and IQM over (seed, preset) runs with stratified-bootstrap CIs and the probability that Ours
  improves on each method (`amot_mj.stats`); the hierarchy minus each method per preset with a
  hierarchical bootstrap (seeds, then the shared episodes); the per-episode mean +- std (as the
  paper reports it).
* `figure`: the Fig. 5 analogue, a panel per preset, mean and band over training seeds; and the
  performance profile over the five presets.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from amot_mj.io import atomic_write_json
from amot_mj.policies.diagnostic import DIAGNOSTICS
from amot_mj.report.evaluation import (
    _env_steps,
    best_seeds,
    copy_progress,
    evaluate_runs,
    freeze_protocol,
)
from amot_mj.report.figures import figure, figure_vdm2c_rmse
from amot_mj.report.names import NAMES, ORDER, RUN_NAMES, SPLIT_DIRS, UNTRAINED, _keys, run_folder
from amot_mj.report.tabulate import paired_ci, tables
from amot_mj.sweep.schema import SweepSpec
from amot_mj.text import plural

__all__ = ["NAMES", "ORDER", "RUN_NAMES", "SPLIT_DIRS", "UNTRAINED", "best_seeds", "copy_progress",
           "evaluate_runs", "figure", "figure_vdm2c_rmse", "freeze_protocol", "paired_ci",
           "report", "run_folder", "tables"]


def report(spec: SweepSpec, runs_dir, results_dir, log=print, sweep_file=None,
           split: str = "test", timing: dict | None = None) -> str:
    """Evaluate, tabulate, plot and choose the seeds to ship, as the sweep's ``evaluate`` section
    says (``episodes``, default 50; ``val_episodes``, default 10; ``episode_steps``).

    ``split="test"`` (the default): the protocol is frozen first (`freeze_protocol`, which
    needs ``sweep_file``), the development evaluation split is evaluated (with the diagnostic
    rows), then the test split once; Table I, the statistics, the marl-eval export and the
    performance profile come from the test split. ``split="evaluation"``: the development split
    only (no test evaluation). ``timing``, a dict, receives the wall seconds of the evaluation
    (``"evaluation"``) and of the tables and figures (``"tables"``)."""
    import time

    t0 = time.perf_counter()
    from amot_mj.sweep.schema import EvaluateSpec

    ev = spec.evaluate or EvaluateSpec()
    n, n_val = ev.episodes, ev.val_episodes
    res = Path(results_dir)
    if split not in ("test", "evaluation"):
        raise ValueError(f"split={split!r} is not 'test' or 'evaluation'")
    if split == "test":
        if sweep_file is None:
            raise ValueError("a test-split report freezes the protocol: pass sweep_file")
        freeze_protocol(sweep_file, res)
    dev = evaluate_runs(spec, runs_dir, res, n, n_val, log=log,
                        episode_steps=ev.episode_steps, split="evaluation",
                        also=("test",) if split == "test" else ())  # one batch of tasks
    evals = dev if split == "evaluation" else evaluate_runs(
        spec, runs_dir, res, n, n_val, log=log, episode_steps=ev.episode_steps,
        split="test")
    t_eval = time.perf_counter()
    copy_progress(spec, runs_dir, res)
    chosen = best_seeds(spec, res)
    atomic_write_json(res / "shipped_seeds.json",
                      {f"{m}/{p}": s for (m, p), s in chosen.items()})
    md = tables(spec, evals, res, shipped=chosen, dev=dev if split == "test" else None,
                split=split)
    figure(spec, res)
    main = {k: r for k, r in evals.items() if k[0] not in DIAGNOSTICS}
    if all("rmse" in r for r in main.values()):
        figure_vdm2c_rmse(list(main.values()), res / "vdm2c_vs_rmse.png")
    from amot_mj.stats import marl_eval_json, performance_profile_figure

    steps = {}
    for (m, p, s) in main:
        summ = None if s is None else run_folder(res / "progress", m, p, s) / "summary.json"
        if summ is not None and summ.is_file():
            steps[(m, p, s)] = _env_steps(summ)
    atomic_write_json(res / "marl_eval.json", marl_eval_json(main, steps=steps))
    if "hrl" in spec.methods and len(spec.presets) > 1:
        scores = {m: np.array([[main[k]["vdm2c"]["mean"] for k in _keys(m, p, spec.seeds)]
                                     for p in spec.presets]).T
                  for m in ORDER if all(k in main for p in spec.presets
                                        for k in _keys(m, p, spec.seeds))}
        performance_profile_figure(scores, NAMES, res / "profile.png",
                                   f"Performance profile over {plural(len(spec.presets), 'preset')} "
                                   f"({split} split)")
    if timing is not None:
        timing.update(evaluation=t_eval - t0, tables=time.perf_counter() - t_eval)
    return md
