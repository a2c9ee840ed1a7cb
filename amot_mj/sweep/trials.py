"""The search's trainings as jobs: its trials (`search_jobs`, every method's trials on every
search preset and seed, at a fraction of the budget) and the confirmation of each method's best
trials at the full budget (`confirm_jobs`), each with its own record (`Job.trial`); and the
check that a trial's run folder on hand ran under the rules its job gives (`check_reuse`)."""

from __future__ import annotations

import dataclasses
from pathlib import Path

from amot_mj.errors import ConfigError
from amot_mj.sweep.jobs import (
    Job,
    _executor_jobs_in,
    _executor_steps,
    _main_steps,
    _sb3_rounded,
    _validation_args,
    make_settings,
    plan,
)
from amot_mj.sweep.schema import SweepSpec
from amot_mj.sweep.search_spec import (
    confirm_of,
    draw_trials,
    keyed,
    search_presets,
    search_seeds,
)
from amot_mj.text import plural


def trial_tag(search: dict, seed: int) -> str:
    """What a trial's name holds beside its method, preset and index: ``""`` for the earlier
    form of a search (`amot_mj.sweep.search_spec.keyed`), else its training seed and budget
    (``_s0_f0.25``; listed trials: ``_s0_n<env_steps>``), so that a trial run under another
    seed or budget never has the same folder."""
    if not keyed(search):
        return ""
    budget = f"f{float(search['fraction']):g}" if "fraction" in search else \
        f"n{int(search['env_steps'])}"
    return f"_s{seed}_{budget}"


def search_jobs(spec: SweepSpec, runs_dir: str | Path) -> list[Job]:
    """The search's trials (empty without a ``search`` section), after the executors of the
    hierarchy's trials where they have their own (a random search's ``fraction``).

    Args:
        spec: The sweep.
        runs_dir: The local root of the run folders; the trials train in
            ``<runs_dir>/<sweep>/search/``.

    Returns:
        The search's jobs, per search seed: a random search's own executors first (keys
        ``search/executors<tag>/k<k>``), then one job per (preset, method, trial), keyed
        ``search/<method>_<preset><tag>_t<trial>`` (`trial_tag`: empty for the earlier form,
        else ``_s<seed>_f<fraction>``), each with its record in ``Job.trial``.

    Raises:
        ConfigError: A trial's settings are refused (`make_settings`), or a budget of
            ``"match"`` without the hierarchy's trials.
    """
    if spec.search is None:
        return []
    s, root = spec.search, Path(runs_dir) / spec.name
    sdir = root / "search"
    trials = draw_trials(s)
    fraction = float(s["fraction"]) if "fraction" in s else None
    jobs = []
    for seed in search_seeds(s):
        tag = trial_tag(s, seed)
        if fraction is None:
            ex_dir = root / f"seed{seed}" / "executors"
            ex_keys = [f"seed{seed}/executors/k{k}" for k in (spec.executors.k if spec.executors
                                                               else [])]
        else:
            ex_dir = sdir / f"executors{tag}"
            ex_jobs = _executor_jobs_in(spec, sdir, seed, "search", fraction,
                                        f"executors{tag}") if "hrl" in trials else []
            jobs += ex_jobs
            ex_keys = [j.key for j in ex_jobs]
        for preset in search_presets(spec):
            jobs += _trials_on(spec, preset, seed, tag, trials, fraction, sdir, ex_dir, ex_keys)
    return jobs


def _trials_on(spec: SweepSpec, preset: str, seed: int, tag: str, trials: dict,
               fraction: float | None, sdir: Path, ex_dir: Path, ex_keys: list) -> list[Job]:
    """Every method's trials on one search preset with one training seed."""
    from amot_mj.config import load_config

    s = spec.search
    period = load_config(preset).coordinator_period
    h_set = make_settings("coordinator", {}, spec.methods["hrl"].args if "hrl" in spec.methods
                          else {}, "methods.hrl", check=False)
    if fraction is None:
        steps = int(s["env_steps"])
        decisions = _sb3_rounded(steps // period, h_set)
        if "hrl" in trials:  # the hierarchy's trial budget, as SB3 rounds it, sets everyone's
            steps = decisions * period
        h_total = steps // period
    else:
        h_total = max(1, int(round(int(spec.methods["hrl"].total_steps) * fraction))) \
            if "hrl" in trials else 0
        decisions = _sb3_rounded(h_total, h_set) if "hrl" in trials else 0
        steps = _executor_steps(spec, fraction) + decisions * period
    jobs = []
    for method, options in trials.items():
        for t, over in enumerate(options):
            args = {**spec.methods[method].args, **_validation_args(spec, method, period), **over}
            name = f"{method}_{preset}{tag}_t{t}"
            key = f"search/{name}"
            record = {"phase": "search", "method": method, "preset": preset, "seed": seed,
                      "trial": t, "args": dict(over)}
            if method == "hrl":
                fixed = {"preset": preset, "executors": str(ex_dir), "runs_dir": str(sdir),
                         "run_name": name, "total_steps": h_total, "seed": seed}
                jobs.append(Job(key, "coordinator", make_settings("coordinator", fixed, args, key),
                                sdir / name, h_total, deps=ex_keys, per_step=period,
                                method=method, trial=record))
            else:
                own = steps
                if "hrl" not in trials and fraction is not None:
                    own = max(1, int(round(_main_steps(spec, method, preset) * fraction)))
                fixed = {"algo": method, "preset": preset, "runs_dir": str(sdir),
                         "run_name": name, "total_steps": own, "seed": seed}
                jobs.append(Job(key, "marl", make_settings("marl", fixed, args, key),
                                sdir / name, own, method=method, trial=record))
    return jobs


def confirm_jobs(spec: SweepSpec, runs_dir: str | Path, ranking: dict | None) -> list[Job]:
    """The confirmation (empty without ``search.confirm``): each searched method's ``top`` best
    trials of the search, each trained at the method's full budget on the confirmation's preset
    and seed, exactly as its main training there would be (a hierarchy over that seed's
    executors).

    Args:
        spec: The sweep.
        runs_dir: The local root of the run folders; the confirmations train in
            ``<runs_dir>/<sweep>/search/confirm/``.
        ranking: {method: [trial indices, best first]}: the scored search's ranking (what
            `amot_mj.sweep.choice.rank` returns under ``"ranking"``).

    Returns:
        One job per (method, trial confirmed), best first, keyed
        ``search/confirm/<method>_<preset>_s<seed>_t<trial>``, each with its record in
        ``Job.trial`` (its rank among the search's trials in ``"rank"``).

    Raises:
        ConfigError: A confirmation without the search's ranking (it follows the scored
            search), or a ranking that lacks a searched method or has too few trials.
    """
    c = confirm_of(spec)
    if c is None:
        return []
    trials = draw_trials(spec.search)
    if ranking is None:
        raise ConfigError(f"sweep {spec.name}: the confirmation trains the search's best trials; "
                          "score the search first (its ranking, <results>/search/ranking.json)")
    short = sorted(m for m in trials if len(ranking.get(m) or []) < c["top"])
    if short:
        raise ConfigError(f"sweep {spec.name}: the search's ranking lacks methods {short} or "
                          f"ranks fewer than the {plural(c['top'], 'trial')} to confirm")
    sub = dataclasses.replace(spec, presets=[c["preset"]], seeds=[c["seed"]],
                              methods={m: spec.methods[m] for m in trials})
    root = Path(runs_dir) / spec.name / "search" / "confirm"
    jobs = []
    for r in range(c["top"]):
        pick = {m: ranking[m][r] for m in trials}
        choice = {f"{m}/*": {"trial": t, "args": trials[m][t]} for m, t in pick.items()}
        for j in plan(sub, runs_dir, choice):
            if j.method is None:  # the executors: the seed's own, shared with its main runs
                continue
            t = pick[j.method]
            name = f"{j.method}_{c['preset']}_s{c['seed']}_t{t}"
            record = {"phase": "confirm", "method": j.method, "preset": c["preset"],
                      "seed": c["seed"], "trial": t, "rank": r, "args": dict(trials[j.method][t])}
            settings = dataclasses.replace(j.settings, runs_dir=str(root), run_name=name)
            jobs.append(dataclasses.replace(j, key=f"search/confirm/{name}", settings=settings,
                                            run_dir=root / name, trial=record))
    return jobs


# a setting's name in a run's config.json where the trainer records it under another name
_RECORDED_AS = {"maddpg": {"lr": "actor_lr"}}


def recorded_rules(saved: dict) -> dict:
    """A run folder's ``config.json`` content as {setting: value} of the trainer settings it
    records: the preset (its config's name), the training seed, and the hyperparameters (a
    MARL run's ``hp``, a coordinator's ``hyper``) under the sweep's names for them."""
    if isinstance(saved.get("hp"), dict):  # MAPPO, MADDPG
        rec = dict(saved["hp"])
        for name, as_ in _RECORDED_AS.get(saved.get("kind"), {}).items():
            if as_ in rec:
                rec[name] = rec[as_]
    else:  # a coordinator: its SB3 hyperparameters, the seed beside them
        rec = {**(saved.get("hyper") if isinstance(saved.get("hyper"), dict) else {}),
               "seed": saved.get("seed")}
    cfg = saved.get("config")
    rec["preset"] = cfg.get("name") if isinstance(cfg, dict) else None
    return rec


def reuse_mismatch(job: Job, saved: dict) -> dict:
    """{rule: (recorded, asked)} where a trial's run folder (``saved``, its ``config.json``)
    ran under other rules than ``job`` gives: its preset, training seed or any of the trial's
    arguments; {} where they agree."""
    rec = recorded_rules(saved)
    asked = {"preset": job.settings.preset, "seed": job.settings.seed,
             **(job.trial or {}).get("args", {})}
    return {k: (rec[k], v) for k, v in asked.items() if k in rec and rec[k] != v}


def check_reuse(jobs: list[Job], runs) -> None:
    """Refuse to reuse a search trial's or a confirmation's run folder that ran under other
    rules than its job gives (`reuse_mismatch`), before anything trains or is scored.

    Args:
        jobs: The sweep's jobs; those with a ``trial`` record and a ``config.json`` on hand are
            checked.
        runs: Where the run folders live: a local folder or a `amot_mj.cluster.Runs`.

    Raises:
        ConfigError: Naming the trial, what differs (recorded, asked) and the fix.
    """
    from amot_mj.cluster import Runs

    runs = Runs.coerce(runs)
    store = runs.store()
    for j in jobs:
        rel = f"{runs.rel(j.run_dir)}/config.json"
        if j.trial is None or not store.is_file(rel):
            continue
        diff = reuse_mismatch(j, store.read_json(rel, "run config"))
        if diff:
            raise ConfigError(f"search trial {j.key} ran under other rules than the sweep file "
                              f"gives (recorded, asked): {diff}; its run folder "
                              f"{runs.where(j.run_dir)} is not reused: delete it to train the "
                              "trial again, or restore the sweep file it ran under")
