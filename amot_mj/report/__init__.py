"""After a sweep: evaluate every training seed, tabulate over seeds, compare paired, plot.

* `evaluate_runs`: each (method, preset, training seed) on a split's seeds, and the untrained
  rows (Greedy, the scripted pair rule, the Oracle) once per preset, cached as JSON under
  ``<results>/test/`` (protocol 1's test split, Table I v1) or ``<results>/test2/`` (protocol
  2's), ``<results>/eval/`` (the development evaluation split) and ``<results>/val/``
  (protocol 1) or ``<results>/sel/`` (protocol 2: the selection seeds): what to ship; a
  finished file is never recomputed.
* `freeze_protocol` (`amot_mj.report.freeze`): before the test split is first evaluated, the
  sweep file's sha256, the git tree hash of ``amot_mj/`` and the commit go to
  ``<results>/protocol.json``; the test split is evaluated only while all three match.
* `marl_eval_export` (`amot_mj.report.export`): the marl-eval JSON, each run's validation
  checks as steps counted in its whole budget.
* `tables`: Table I as the mean +- std over training seeds of each seed's mean; rliable's mean
  and IQM over (seed, preset) runs with stratified-bootstrap CIs and the probability that Ours
  improves on each method (`amot_mj.stats`); the hierarchy minus each method per preset with a
  hierarchical bootstrap (seeds, then the shared episodes); the per-episode mean +- std (as the
  paper reports it).
* `figure`: the Fig. 5 analogue, a grid of panels, one per preset, mean and band over training
  seeds; and `profile`, the performance profile over the presets of Oracle-normalised scores.
"""

from __future__ import annotations

from pathlib import Path

from amot_mj.io import atomic_write_json
from amot_mj.policies.diagnostic import DIAGNOSTICS
from amot_mj.report.evaluation import best_seeds, copy_progress, evaluate_runs
from amot_mj.report.export import marl_eval_export
from amot_mj.report.figures import figure, figure_vdm2c_rmse, profile
from amot_mj.report.freeze import check_frozen, freeze_protocol
from amot_mj.report.names import NAMES, ORDER, RUN_NAMES, SPLIT_DIRS, UNTRAINED, run_folder
from amot_mj.report.tabulate import paired_ci, tables
from amot_mj.sweep.schema import SweepSpec

__all__ = ["NAMES", "ORDER", "RUN_NAMES", "SPLIT_DIRS", "UNTRAINED", "best_seeds", "check_frozen",
           "copy_progress", "evaluate_runs", "figure", "figure_vdm2c_rmse", "freeze_protocol",
           "marl_eval_export", "paired_ci", "profile", "report", "run_folder", "tables"]


def report(spec: SweepSpec, runs_dir, results_dir, log=print, sweep_file=None,
           split: str = "test", timing: dict | None = None) -> str:
    """Evaluate, tabulate, plot and choose the seeds to ship, as the sweep's ``evaluate`` section
    says (``episodes``, default 50; ``val_episodes``, default 10; ``episode_steps``).

    Args:
        spec: The sweep.
        runs_dir: Where its run folders live: a folder or a `amot_mj.cluster.Runs`.
        results_dir: Where the evaluations, tables and figures go (``results/<sweep>``).
        log: Called with each line of progress.
        sweep_file: The sweep file, whose sha256 the frozen protocol records; needed for the
            test split.
        split: ``"test"``: the protocol is frozen first (`freeze_protocol`), the development
            evaluation split is evaluated (with the diagnostic rows), then the sweep
            protocol's test split (``test``, or ``test2`` under protocol 2) once, each of its
            evaluations only while the freeze matches the checkout (`check_frozen`); Table I,
            the statistics, the marl-eval export and the performance profile come from the
            test split. ``"evaluation"``: the development split only.
        timing: A dict that receives the wall seconds of the evaluation (``"evaluation"``) and
            of the tables and figures (``"tables"``); None: not timed.

    Returns:
        The tables as Markdown (what ``table1.md`` holds).

    Raises:
        ValueError: ``split`` is neither ``"test"`` nor ``"evaluation"``, or a test split has
            no ``sweep_file``.
        ProtocolError: The frozen protocol does not match the sweep file, the code or the
            commit, or the checkout cannot be identified (`amot_mj.report.freeze`).
    """
    import time

    if spec.table is not None:  # the generalists' table over layouts
        from amot_mj.report import over_layouts

        return over_layouts.report(spec, runs_dir, results_dir, log=log, sweep_file=sweep_file,
                                   split=split, timing=timing)
    t0 = time.perf_counter()
    from amot_mj.sweep.schema import EvaluateSpec

    ev = spec.evaluate or EvaluateSpec()
    n, n_val = ev.episodes, ev.val_episodes
    res = Path(results_dir)
    from amot_mj.report.freeze import report_guard
    from amot_mj.sweep.protocol import test_split

    test, guard = test_split(spec.protocol), report_guard(split, sweep_file, res)
    dev = evaluate_runs(spec, runs_dir, res, n, n_val, log=log,
                        episode_steps=ev.episode_steps, split="evaluation",
                        also=(test,) if split == "test" else (), guard=guard)  # one batch
    evals = dev if split == "evaluation" else evaluate_runs(
        spec, runs_dir, res, n, n_val, log=log, episode_steps=ev.episode_steps,
        split=test, guard=guard)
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
    atomic_write_json(res / "marl_eval.json", marl_eval_export(main, res / "progress"))
    profile(spec, main, res / "profile.png", split)
    if timing is not None:
        timing.update(evaluation=t_eval - t0, tables=time.perf_counter() - t_eval)
    return md
