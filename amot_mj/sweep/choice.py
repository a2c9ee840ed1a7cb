"""The search's choice. Every trial is scored by VDM2C on the selection stream (protocol 1: the
validation seeds; `amot_mj.sweep.protocol`), its score the mean over its (preset, seed) runs
(`rank`). Without a confirmation each method's best trial is chosen (per search preset where
there are several); with one, each method's best trials are trained again at the full budget
and the best of those is chosen (`choose`). `read_ranking` and `read_choice` read them back."""

from __future__ import annotations

import json
from pathlib import Path

from amot_mj.errors import ConfigError
from amot_mj.io import atomic_write_json, read_json
from amot_mj.sweep.portable import portable_paths
from amot_mj.sweep.schema import SweepSpec
from amot_mj.sweep.search_spec import (
    confirm_of,
    draw_trials,
    keyed,
    search_presets,
    search_rules,
)
from amot_mj.sweep.trials import check_reuse, confirm_jobs, search_jobs
from amot_mj.text import plural


def _episodes_split(spec: SweepSpec) -> tuple[int, str]:
    """The scoring episodes per run (``search.val_episodes``) and their split."""
    from amot_mj.sweep.protocol import default_episodes, selection_split

    return (int(spec.search.get("val_episodes", default_episodes(spec.protocol))),
            selection_split(spec.protocol))


def _record(spec: SweepSpec, results_dir, name: str, what: str) -> dict | None:
    """``<results>/search/<name>`` made for this sweep, its trials and its rules (None where it is
    not there yet); ConfigError where it was made for others."""
    f = Path(results_dir) / "search" / name
    if spec.search is None or not f.is_file():
        return None
    d = read_json(f, what, ("sweep",), "delete it; the next sweep run scores the trials again")
    n, split = _episodes_split(spec)
    rules = search_rules(spec, n, split)
    if d["sweep"] != spec.name or d.get("trials") != draw_trials(spec.search):
        raise ConfigError(f"{f} was made for other search trials (sweep {d['sweep']!r}); delete "
                          "it and the search runs, or restore the sweep file it was made with")
    if d.get("rules", None if keyed(spec.search) else rules) != rules:  # the earlier form's
        # files lack their rules and stand for what they always did
        raise ConfigError(f"{f} was made under other search rules ({d.get('rules')}, the sweep "
                          f"file gives {rules}); delete it, or restore the sweep file it was "
                          "made with")
    return d


def read_choice(spec: SweepSpec, results_dir: str | Path) -> dict | None:
    """The search's choice from ``<results>/search/choice.json``.

    Args:
        spec: The sweep; its name, drawn trials and search rules (presets, seeds, budget,
            scoring episodes and split, confirmation) must be those the choice was made for.
        results_dir: The sweep's results folder (``results/<sweep>``).

    Returns:
        The choice as `choose` returned it, or None where the sweep has no search or the
        choice is not made yet.

    Raises:
        ConfigError: The file was made for another sweep, other trials or other rules.
    """
    d = _record(spec, results_dir, "choice.json", "search choice")
    if d is not None and "choice" not in d:
        raise ConfigError(f"{Path(results_dir) / 'search' / 'choice.json'} lacks its choice; "
                          "delete it, and the next sweep run chooses again")
    return None if d is None else d["choice"]


def read_ranking(spec: SweepSpec, results_dir: str | Path) -> dict | None:
    """The scored search's record from ``<results>/search/ranking.json`` (a search with a
    confirmation writes it before the confirmation trains).

    Args:
        spec: The sweep; its name, trials and search rules must be those it was made for.
        results_dir: The sweep's results folder.

    Returns:
        The record as `rank` returned it, or None where it is not made yet (or the search has
        no confirmation).

    Raises:
        ConfigError: The file was made for another sweep, other trials or other rules.
    """
    if confirm_of(spec) is None:
        return None
    d = _record(spec, results_dir, "ranking.json", "search ranking")
    if d is not None and not isinstance(d.get("ranking"), dict):
        raise ConfigError(f"{Path(results_dir) / 'search' / 'ranking.json'} lacks its ranking; "
                          "delete it, and the next sweep run scores the search again")
    return d


def _score_runs(spec: SweepSpec, jobs: list, runs, out: Path, log, what: str) -> dict:
    """{job key: mean VDM2C} of trained trials on the scoring episodes, each cached as
    ``<out>/<run>.json`` with the rules it holds for (key, budget, seed, arguments); the missing
    ones are evaluated as Ray tasks (one CPU each). A cached score under other rules (the
    earlier form's files: without rules, reused) is scored again."""
    from amot_mj.cluster import Runs, evaluate_all

    runs = Runs.coerce(runs)
    n, split = _episodes_split(spec)
    check_reuse(jobs, runs)
    strict = keyed(spec.search)
    todo = []
    for job in jobs:
        f = out / f"{job.run_dir.name}.json"
        rules = {"key": job.key, "total_steps": job.total_steps, "seed": job.trial["seed"],
                 "args": job.trial["args"]}
        old = read_json(f, "trial score", ("episodes",)) if f.is_file() else None
        if old and old["episodes"] == n and old.get("split", "validation") == split and \
                old.get("rules", None if strict else rules) == rules:
            continue
        ex = job.executors
        todo.append((f, rules, {"method": job.method, "preset": job.trial["preset"],
                                "episodes": n, "split": split, "episode_steps": None,
                                "run": str(job.run_dir) if runs.direct else runs.rel(job.run_dir),
                                "executors": None if ex is None else runs.rel(Path(ex))}))
    for f, _, _ in todo:
        log(f"  scoring {f.stem} on {plural(n, split + ' episode')}")
    evaluate_all([i for _, _, i in todo], runs, log, what,  # each written as it arrives
                 on_result=lambda i, r: atomic_write_json(  # no machine's paths in the results
                     todo[i][0], portable_paths({**r, "rules": todo[i][1]}, spec.name)))
    return {j.key: float(read_json(out / f"{j.run_dir.name}.json", "trial score",
                                   ("vdm2c",))["vdm2c"]["mean"]) for j in jobs}


def _mean(values) -> float:
    values = list(values)
    return sum(values) / len(values)


def rank(spec: SweepSpec, runs_dir, results_dir: str | Path, log=print) -> dict:
    """Score every search trial (`search_jobs`; they have trained) and rank each method's.

    Args:
        spec: The sweep, with a ``search`` section.
        runs_dir: Where the run folders live: a local folder or a `amot_mj.cluster.Runs`.
        results_dir: The sweep's results folder; each run's score is cached as
            ``search/<run>.json`` there, and ``search/scores.json`` (with a confirmation also
            ``search/ranking.json``) is written.
        log: Called with each line of progress.

    Returns:
        {``"sweep"``, ``"trials"``, ``"rules"`` (`amot_mj.sweep.search_spec.search_rules`),
        ``"episodes"``, ``"split"``, ``"runs"``: {method: [{``"<preset>/seed<s>"``: score} of
        each trial]}, ``"scores"``: {method: [each trial's mean over its runs]},
        ``"ranking"``: {method: [trial indices, best first; ties to the earlier trial]}}.

    Raises:
        ConfigError: A trial's run folder ran under other rules (`check_reuse`).
    """
    from amot_mj.cluster import Runs

    runs = Runs.coerce(runs_dir)
    out = Path(results_dir) / "search"
    n, split = _episodes_split(spec)
    trials = draw_trials(spec.search)
    jobs = [j for j in search_jobs(spec, runs.plan_root()) if j.trial is not None]
    scores = _score_runs(spec, jobs, runs, out, log, "trial scores")
    per = {m: [{} for _ in v] for m, v in trials.items()}
    for j in jobs:
        per[j.method][j.trial["trial"]][f"{j.trial['preset']}/seed{j.trial['seed']}"] = \
            scores[j.key]
    means = {m: [_mean(d.values()) for d in v] for m, v in per.items()}
    ranking = {m: sorted(range(len(v)), key=lambda i, v=v: (-v[i], i)) for m, v in means.items()}
    rec = {"sweep": spec.name, "trials": trials, "rules": search_rules(spec, n, split),
           "episodes": n, "split": split, "runs": per, "scores": means, "ranking": ranking}
    by_preset = {f"{m}/{p}": [_mean(x for k, x in d.items() if k.split("/")[0] == p)
                              for d in per[m]] for m in per for p in search_presets(spec)}
    atomic_write_json(out / "scores.json", {"sweep": spec.name, "val_episodes": n,
                                            "split": split, "scores": by_preset, "runs": per})
    if confirm_of(spec) is not None:
        atomic_write_json(out / "ranking.json", rec)
        log(f"  search ranking: {json.dumps(ranking)}")
    return rec


def choose(spec: SweepSpec, runs_dir, results_dir: str | Path, log=print) -> dict:
    """Make the search's choice and write ``<results>/search/choice.json``: every trial's
    per-(preset, seed) scores, the ranking, the confirmed trials' full-budget scores and the
    choice.

    Without ``confirm``: each method's best trial by its score (`rank`) on each search preset
    (the mean over its seeds there); with one search preset, for every preset. With
    ``confirm``: the best of each method's confirmed trials (`confirm_jobs`, trained at the full
    budget), by their scores on the same episodes; ties go to the better-ranked trial.

    Args:
        spec: The sweep, with a ``search`` section; its trials (and confirmations) have
            trained.
        runs_dir: Where the run folders live: a local folder or a `amot_mj.cluster.Runs`.
        results_dir: The sweep's results folder; each confirmation's score is cached as
            ``search/confirm/<run>.json`` there.
        log: Called with each line of progress.

    Returns:
        {``"<method>/<preset>"`` (``"<method>/*"`` with one search preset, or a
        confirmation): {``"trial"``: the chosen trial's index, ``"args"``: its arguments,
        ``"val_vdm2c"``: its score (the confirmed one's at the full budget), and with a
        confirmation ``"search_score"``}}.

    Raises:
        ConfigError: A trial's run folder ran under other rules (`check_reuse`), or a record
            on file was made for other trials or rules.
    """
    from amot_mj.cluster import Runs

    runs = Runs.coerce(runs_dir)
    out = Path(results_dir) / "search"
    c = confirm_of(spec)
    rec = (read_ranking(spec, results_dir) if c else None) or rank(spec, runs, results_dir, log)
    trials, choice, confirmed = draw_trials(spec.search), {}, None
    if c is None:
        presets = search_presets(spec)
        for m, per in rec["runs"].items():
            for p in presets:
                vals = [_mean(x for k, x in d.items() if k.split("/")[0] == p) for d in per]
                best = max(range(len(vals)), key=lambda i, v=vals: (v[i], -i))
                choice[f"{m}/{p}" if len(presets) > 1 else f"{m}/*"] = {
                    "trial": best, "args": trials[m][best], "val_vdm2c": vals[best]}
    else:
        jobs = confirm_jobs(spec, runs.plan_root(), rec["ranking"])
        scores = _score_runs(spec, jobs, runs, out / "confirm", log, "confirmation scores")
        confirmed = {m: [] for m in trials}
        for j in jobs:
            t = j.trial["trial"]
            confirmed[j.method].append({"trial": t, "rank": j.trial["rank"],
                                        "search_score": rec["scores"][j.method][t],
                                        "total_steps": j.total_steps,
                                        "full_budget_score": scores[j.key]})
        for m, rows in confirmed.items():
            best = max(rows, key=lambda r: (r["full_budget_score"], -r["rank"]))
            choice[f"{m}/*"] = {"trial": best["trial"], "args": trials[m][best["trial"]],
                                "val_vdm2c": best["full_budget_score"],
                                "search_score": best["search_score"]}
    atomic_write_json(out / "choice.json", {
        "sweep": spec.name, "trials": trials, "rules": rec["rules"], "split": rec["split"],
        "episodes": rec["episodes"],
        "search": {k: rec[k] for k in ("runs", "scores", "ranking")},
        "confirm": None if c is None else {**c, "trials": confirmed}, "choice": choice})
    log(f"  search choice: {json.dumps(choice)}")
    return choice
