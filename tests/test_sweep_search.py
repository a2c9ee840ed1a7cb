"""The search over several presets and seeds and its confirmation at the full budget: the
search section's new keys and their refusals, the plan (trials x presets x seeds at a fraction of
the budget, then the confirmations once the search is scored), the choice of the best confirmed
trial, the refusal of a trial run under other rules, each phase's time, the Table I v2 sweep
file's stated cost, and the tiny sweep end to end."""

import json
import re
import subprocess
import sys
from pathlib import Path

import pytest

from amot_mj.errors import ConfigError
from amot_mj.io import atomic_write_json
from amot_mj.sweep import (
    check_reuse,
    choose,
    confirm_jobs,
    draw_trials,
    executor_jobs,
    load_sweep,
    plan,
    read_choice,
    read_ranking,
    search_jobs,
)
from amot_mj.sweep.runner import first_stage

ROOT = Path(__file__).resolve().parents[1]
SMOKE = ROOT / "sweeps" / "smoke_confirm.yaml"
V2 = ROOT / "sweeps" / "table1_v2.yaml"


def edited(tmp_path, old: str, new: str, src: Path = SMOKE) -> Path:
    text = src.read_text()
    assert re.search(old, text), old
    f = tmp_path / "s.yaml"
    f.write_text(re.sub(old, new, text, count=1))
    return f


# ---- the search section's keys --------------------------------------------------------------
@pytest.mark.parametrize("old,new,says", [
    (r"seeds: \[0, 1\]", "seeds: []", "search.seeds must be a non-empty list"),
    (r"seeds: \[0, 1\]", "seeds: [0, 0]", "search.seeds lists 0 more than once"),
    (r"seeds: \[0, 1\]", "seeds: [0, -1]", "search.seeds[1] = -1 must be an integer"),
    (r"seeds: \[0, 1\]", "seeds: [0, x]", "search.seeds[1] = 'x' must be an integer"),
    (r"seeds: \[0, 1\]", "seeds: 1", "search.seeds must be a non-empty list"),
    (r"seeds: \[0, 1\]", "seeds: [0, 1]\n  seed: 0", "give seed (one training seed) or seeds"),
    (r"confirm: \{top: 2, preset: n4m5, seed: 0\}", "confirm: 2",
     "search.confirm must be a mapping {top: <trials>"),
    (r"confirm: \{top: 2, preset: n4m5, seed: 0\}", "confirm: {preset: n4m5}",
     "search.confirm must be a mapping"),
    (r"confirm: \{top: 2, preset: n4m5, seed: 0\}", "confirm: {top: 2, seeds: [0]}",
     "search.confirm must be a mapping"),
    (r"top: 2", "top: 0", "search.confirm.top = 0 must be an integer in 1..3 (each method has "
                          "3 search trials)"),
    (r"top: 2", "top: 4", "search.confirm.top = 4 must be an integer in 1..3"),
    (r"top: 2", "top: true", "search.confirm.top = True must be an integer in 1..3"),
    (r"top: 2", "top: 1.5", "search.confirm.top = 1.5 must be an integer in 1..3"),
    (r"preset: n4m5, seed: 0\}", "preset: n6m6, seed: 0}",
     "search.confirm.preset 'n6m6' is not a preset of the sweep (n4m5, n6m5)"),
    (r"preset: n4m5, seed: 0\}", "preset: ../x, seed: 0}", "search.confirm.preset"),
    (r"preset: n4m5, seed: 0\}", "preset: n4m5, seed: -3}",
     "search.confirm.seed = -3 must be an integer"),
    (r"tau: \[log, 0.002, 0.05\]", "tau: [log, 0, 0.05]", "search range maddpg.tau"),
    (r"tau: \[log, 0.002, 0.05\]", "tau: [uniform, 0.5, 3]", "tau = "),
    (r"train_every: \[choice, 1, 2, 4, 8\]", "train_every: [choice, 0, 2]",
     "train_every = 0 must be an integer in 1.."),
    (r"train_every: \[choice, 1, 2, 4, 8\]", "train_every: [choice, 2.5]",
     "train_every = 2.5 must be an integer"),
    (r"args: \{n_envs: 2, hidden: 8, checkpoint_every: 200\}",
     "args: {n_envs: 2, hidden: 8, checkpoint_every: 200, tau: .nan}",
     "methods.maddpg.args.tau = nan must be a number in (0.0, 1.0]"),
    (r"args: \{n_envs: 2, hidden: 8, checkpoint_every: 200\}",
     "args: {n_envs: 2, hidden: 8, checkpoint_every: 200, temperature: 0}",
     "methods.maddpg.args.temperature = 0 must be a number in (0.0, 100.0]"),
    (r"args: \{n_envs: 2, hidden: 8, checkpoint_every: 200\}",
     "args: {n_envs: 2, hidden: 8, checkpoint_every: 200, train_every: 0}",
     "methods.maddpg.args.train_every = 0 must be an integer"),
])
def test_the_new_search_keys_refuse_bad_values_naming_the_key(tmp_path, old, new, says):
    with pytest.raises(ConfigError) as err:
        load_sweep(edited(tmp_path, old, new))
    assert says in str(err.value), err.value


def test_a_coordinator_or_mappo_has_no_target_network(tmp_path):
    f = edited(tmp_path, r"args: \{n_envs: 2, hidden: 8, checkpoint_every: 200\}",
               "args: {n_envs: 2, hidden: 8, checkpoint_every: 200, tau: 0.01}",
               ROOT / "sweeps" / "smoke.yaml")
    with pytest.raises(ConfigError, match="--tau is a MADDPG setting .MAPPO has no target"):
        load_sweep(f)
    f = edited(tmp_path, r"hrl: \{learning_rate", "hrl: {tau: [log, 0.01, 0.1], learning_rate")
    with pytest.raises(ConfigError, match=r"search.space.hrl.tau: 'tau' is not a setting of the "
                                          r"coordinator trainer"):
        load_sweep(f)


def test_the_earlier_form_keeps_its_folders_and_its_record():
    """Old sweep files mean what they meant: one seed, no confirmation, the trials' folders and
    scores named as before, and Table I v1's choice on file still read."""
    spec = load_sweep(ROOT / "sweeps" / "table1.yaml")
    keys = [j.key for j in search_jobs(spec, "/r")]
    assert keys[:7] == [f"search/executors/k{k}" for k in range(1, 8)]
    assert "search/maddpg_n4m6_t7" in keys and len(keys) == 7 + 3 * 8
    assert confirm_jobs(spec, "/r", None) == [] and read_ranking(spec, ROOT / "results/table1") \
        is None
    choice = read_choice(spec, ROOT / "results" / "table1")  # made before the rules were kept
    assert set(choice) == {"hrl/*", "mappo/*", "maddpg/*"}


# ---- the plan -------------------------------------------------------------------------------
def test_trials_run_on_every_search_preset_and_seed_at_the_fraction(tmp_path):
    spec = load_sweep(SMOKE)
    jobs = search_jobs(spec, tmp_path)
    trials = [j for j in jobs if j.trial is not None]
    assert len(trials) == 2 * 3 * 2 * 2  # methods x trials x presets x seeds
    assert {(j.method, j.trial["preset"], j.trial["seed"], j.trial["trial"]) for j in trials} == {
        (m, p, s, t) for m in ("hrl", "maddpg") for p in ("n4m5", "n6m5") for s in (0, 1)
        for t in range(3)}
    by = {j.key: j for j in jobs}
    # each seed's trials over their own half-budget executors, trained with that seed
    assert by["search/hrl_n6m5_s1_f0.5_t2"].deps == ["search/executors_s1_f0.5/k1",
                                                     "search/executors_s1_f0.5/k2"]
    assert by["search/executors_s1_f0.5/k1"].settings.seed == 1
    assert by["search/executors_s1_f0.5/k1"].total_steps == 64
    t = by["search/maddpg_n4m5_s1_f0.5_t1"]
    assert (t.settings.seed, t.settings.preset, t.total_steps) == (1, "n4m5", 2 * 256 + 32 * 5)
    assert t.settings.tau == draw_trials(spec.search)["maddpg"][1]["tau"]
    assert t.settings.train_every == draw_trials(spec.search)["maddpg"][1]["train_every"]
    assert by["search/hrl_n4m5_s0_f0.5_t0"].total_steps == 32  # decisions: half of 64
    # another fraction or seed never has the same folder
    other = load_sweep(edited(tmp_path, r"fraction: 0.5", "fraction: 0.25"))
    assert not {j.run_dir for j in search_jobs(other, tmp_path)} & {j.run_dir for j in jobs}
    assert len({j.run_dir for j in jobs}) == len(jobs)


def test_the_confirmations_follow_the_scored_search_at_the_full_budget(tmp_path):
    spec = load_sweep(SMOKE)
    with pytest.raises(ConfigError, match="score the search first"):
        confirm_jobs(spec, tmp_path, None)
    stage = {j.key for j in first_stage(spec, tmp_path, None)}  # before the search is scored
    assert not any(k.startswith("search/confirm/") for k in stage)
    assert {j.key for j in search_jobs(spec, tmp_path)} <= stage
    ranking = {"hrl": [2, 0, 1], "maddpg": [1, 2, 0]}
    conf = confirm_jobs(spec, tmp_path, ranking)
    assert [j.key for j in conf] == ["search/confirm/hrl_n4m5_s0_t2",
                                     "search/confirm/maddpg_n4m5_s0_t1",
                                     "search/confirm/hrl_n4m5_s0_t0",
                                     "search/confirm/maddpg_n4m5_s0_t2"]
    # once scored, the confirmations and no more trials
    stage = {j.key for j in first_stage(spec, tmp_path, None, {"ranking": ranking})}
    assert {j.key for j in conf} <= stage and not any(
        k.startswith("search/") and "/confirm/" not in k for k in stage)
    # each exactly as the method's main run on that preset and seed, with the trial's arguments
    trials = draw_trials(spec.search)
    main = {j.key: j for j in plan(spec, tmp_path, {f"{m}/*": {"trial": 0, "args": v[0]}
                                                    for m, v in trials.items()})}
    by = {j.key: j for j in conf}
    h, m = by["search/confirm/hrl_n4m5_s0_t0"], by["search/confirm/maddpg_n4m5_s0_t2"]
    assert h.total_steps == main["seed0/coordinator_n4m5"].total_steps == 64
    assert m.total_steps == main["seed0/maddpg_n4m5"].total_steps == 2 * 256 + 64 * 5
    assert h.deps == ["seed0/executors/k1", "seed0/executors/k2"]  # the seed's own executors
    assert h.executors == str(tmp_path / "smoke_confirm" / "seed0" / "executors")
    assert (h.settings.learning_rate, m.settings.tau) == (trials["hrl"][0]["learning_rate"],
                                                         trials["maddpg"][2]["tau"])
    assert m.run_dir == tmp_path / "smoke_confirm" / "search" / "confirm" / "maddpg_n4m5_s0_t2"
    assert (m.settings.runs_dir, m.settings.run_name) == (str(m.run_dir.parent), m.run_dir.name)
    assert (m.trial["rank"], m.trial["phase"], m.trial["seed"]) == (1, "confirm", 0)
    # a confirmation seed beyond the sweep's seeds gets its own full-budget executors
    other = load_sweep(edited(tmp_path, r"preset: n4m5, seed: 0\}", "preset: n6m5, seed: 7}"))
    assert "seed7/executors/k1" in {j.key for j in executor_jobs(other, tmp_path)}
    assert confirm_jobs(other, tmp_path, ranking)[0].deps == ["seed7/executors/k1",
                                                              "seed7/executors/k2"]
    assert not any(j.key.startswith("seed7/") for j in plan(other, tmp_path, {
        f"{m}/*": {"trial": 0, "args": v[0]} for m, v in trials.items()}) if j.method)


# ---- the choice -----------------------------------------------------------------------------
def _score(f: Path, job, vdm2c: float, episodes: int = 1, split: str = "validation") -> None:
    atomic_write_json(f, {"episodes": episodes, "split": split, "vdm2c": {"mean": vdm2c},
                          "wall_s": 2.0, "rules": {"key": job.key, "total_steps": job.total_steps,
                                                   "seed": job.trial["seed"],
                                                   "args": job.trial["args"]}})


def test_the_choice_is_the_best_confirmed_trial(tmp_path):
    spec, runs, res = load_sweep(SMOKE), tmp_path / "runs", tmp_path / "res"
    # search scores: trial 2 best, then 0, then 1 (their mean over the 4 runs)
    search = {0: [50, 50, 50, 50], 1: [10, 20, 30, 40], 2: [70, 70, 60, 60]}
    for j in search_jobs(spec, runs):
        if j.trial is not None:
            i = ["n4m5/0", "n6m5/0", "n4m5/1", "n6m5/1"].index(
                f"{j.trial['preset']}/{j.trial['seed']}")
            _score(res / "search" / f"{j.run_dir.name}.json", j, search[j.trial["trial"]][i])
    from amot_mj.sweep import rank

    rec = rank(spec, runs, res, log=lambda *_: None)
    assert rec["ranking"] == {"hrl": [2, 0, 1], "maddpg": [2, 0, 1]}
    assert rec["scores"]["hrl"] == [50, 25, 65]
    assert rec["runs"]["maddpg"][1] == {"n4m5/seed0": 10, "n6m5/seed0": 20, "n4m5/seed1": 30,
                                        "n6m5/seed1": 40}
    assert read_ranking(spec, res) == json.loads((res / "search" / "ranking.json").read_text())
    # at the full budget the runner-up does better: it is the choice
    for j in confirm_jobs(spec, runs, rec["ranking"]):
        _score(res / "search" / "confirm" / f"{j.run_dir.name}.json", j,
               {2: 60.0, 0: 75.0}[j.trial["trial"]])
    choice = choose(spec, runs, res, log=lambda *_: None)
    trials = draw_trials(spec.search)
    assert choice == {f"{m}/*": {"trial": 0, "args": trials[m][0], "val_vdm2c": 75.0,
                                 "search_score": 50.0} for m in ("hrl", "maddpg")}
    assert read_choice(spec, res) == choice
    d = json.loads((res / "search" / "choice.json").read_text())
    assert d["search"]["ranking"] == rec["ranking"] and d["search"]["runs"] == rec["runs"]
    assert d["confirm"]["trials"]["hrl"] == [
        {"trial": 2, "rank": 0, "search_score": 65.0, "total_steps": 64, "full_budget_score": 60.0},
        {"trial": 0, "rank": 1, "search_score": 50.0, "total_steps": 64, "full_budget_score": 75.0}]
    assert d["rules"] == {"presets": ["n4m5", "n6m5"], "seeds": [0, 1], "fraction": 0.5,
                          "episodes": 1, "split": "validation", "protocol": 1,
                          "confirm": {"top": 2, "preset": "n4m5", "seed": 0}}
    # a tie at the full budget goes to the better-ranked trial
    for j in confirm_jobs(spec, runs, rec["ranking"]):
        _score(res / "search" / "confirm" / f"{j.run_dir.name}.json", j, 70.0)
    assert choose(spec, runs, res, log=lambda *_: None)["hrl/*"]["trial"] == 2
    # the plan's main runs take the choice, the variants their base's
    jobs = {j.key: j for j in plan(spec, runs, choice)}
    assert jobs["seed0/maddpg_n6m5"].settings.tau == trials["maddpg"][0]["tau"]
    # the records hold for their rules only: another scoring budget refuses them
    other = load_sweep(edited(tmp_path, r"\n  val_episodes: 1", "\n  val_episodes: 2"))
    for read in (read_choice, read_ranking):
        with pytest.raises(ConfigError, match="other search rules"):
            read(other, res)


def test_without_confirm_each_search_preset_chooses_over_its_seeds(tmp_path):
    spec = load_sweep(edited(tmp_path, r"  confirm: \{top: 2, preset: n4m5, seed: 0\}\n", ""))
    runs, res = tmp_path / "runs", tmp_path / "res"
    for j in search_jobs(spec, runs):
        if j.trial is not None:  # trial 1 best on n4m5, trial 0 on n6m5
            best = 1 if j.trial["preset"] == "n4m5" else 0
            _score(res / "search" / f"{j.run_dir.name}.json", j,
                   60.0 + 10 * (j.trial["trial"] == best) + j.trial["seed"])
    choice = choose(spec, runs, res, log=lambda *_: None)
    assert {k: v["trial"] for k, v in choice.items()} == {
        "hrl/n4m5": 1, "hrl/n6m5": 0, "maddpg/n4m5": 1, "maddpg/n6m5": 0}
    assert choice["hrl/n4m5"]["val_vdm2c"] == 70.5  # the mean over seeds 0 and 1
    assert not (res / "search" / "ranking.json").exists()


def test_the_runner_scores_the_search_before_it_confirms_and_resumes_between(tmp_path,
                                                                            monkeypatch):
    """The sweep's order, its trainings and scorings stood in for: the executors and the trials,
    their scores, only then the confirmations and theirs, then the main runs; interrupted after
    the ranking, it resumes with the confirmations alone."""
    import contextlib

    import amot_mj.cluster as cluster
    from amot_mj.sweep import runner

    spec, runs, res = load_sweep(SMOKE), tmp_path / "runs", tmp_path / "res"
    events = []

    def trained(spec, todo, jobs, log, runs=None, state=None, prior=None):
        if todo:
            events.append(("train", sorted(j.key for j in todo)))
        for j in todo:
            atomic_write_json(j.run_dir / "summary.json", {"num_timesteps": j.total_steps,
                                                           "wall_s": 1.0})
            state[j.key] = "done"

    def scored(items, runs, log=print, what="", on_result=None):
        events.append(("score", what, len(items)))
        for i, item in enumerate(items):
            on_result(i, {"episodes": item["episodes"], "split": item["split"], "wall_s": 0.5,
                          "vdm2c": {"mean": float(sum(map(ord, item["run"])) % 97)}})
        return []

    monkeypatch.setattr(runner, "_run_jobs", trained)
    monkeypatch.setattr(cluster, "evaluate_all", scored)
    monkeypatch.setattr(cluster, "ray_session", lambda *a, **k: contextlib.nullcontext())
    phases = {}
    runner.run_sweep(spec, runs, results_dir=res, log=lambda *_: None, phases=phases)
    assert [e[0] for e in events] == ["train", "score", "train", "score", "train"]
    first, conf, main = events[0][1], events[2][1], events[4][1]
    assert len([k for k in first if k.startswith("search/") and "executors" not in k]) == 24
    assert not any(k.startswith("search/confirm/") for k in first)
    assert events[1][1:] == ("trial scores", 24) and events[3][1:] == ("confirmation scores", 4)
    assert conf == sorted(j.key for j in confirm_jobs(spec, runs, read_ranking(spec, res)
                                                      ["ranking"]))
    assert main == ["seed0/coordinator_n4m5", "seed0/coordinator_n6m5", "seed0/maddpg_n4m5",
                    "seed0/maddpg_n6m5"]
    assert set(phases) == {"search", "confirmation", "main"}
    choice = read_choice(spec, res)
    # interrupted once the search was scored: the confirmations train again, the trials do not
    (res / "search" / "choice.json").unlink()
    for j in confirm_jobs(spec, runs, read_ranking(spec, res)["ranking"]):
        (j.run_dir / "summary.json").unlink()
        (res / "search" / "confirm" / f"{j.run_dir.name}.json").unlink()
    events.clear()
    runner.run_sweep(spec, runs, results_dir=res, log=lambda *_: None, phases={})
    assert [e[0] for e in events] == ["train", "score"] and events[0][1] == conf
    assert events[1][1:] == ("confirmation scores", 4) and read_choice(spec, res) == choice


# ---- reuse ----------------------------------------------------------------------------------
def test_a_trial_run_under_other_rules_is_refused(tmp_path):
    spec, runs, res = load_sweep(SMOKE), tmp_path / "runs", tmp_path / "res"
    jobs = {j.key: j for j in search_jobs(spec, runs)}
    j = jobs["search/maddpg_n4m5_s1_f0.5_t1"]
    args = draw_trials(spec.search)["maddpg"][1]
    saved = {"kind": "maddpg", "config": {"name": "n4m5"},
             "hp": {"actor_lr": args["lr"], "gamma": args["gamma"], "hidden": args["hidden"],
                    "tau": args["tau"], "train_every": args["train_every"], "seed": 1}}
    atomic_write_json(j.run_dir / "config.json", saved)
    check_reuse(list(jobs.values()), runs)  # the same rules: reused
    atomic_write_json(j.run_dir / "config.json", {**saved, "hp": {**saved["hp"], "tau": 0.5}})
    with pytest.raises(ConfigError, match=r"search trial search/maddpg_n4m5_s1_f0.5_t1 ran under "
                                          r"other rules .* \{'tau': \(0.5, 0.04347\)\}.*delete it"):
        check_reuse(list(jobs.values()), runs)
    # a coordinator trial's record: another training seed, or another preset
    h = jobs["search/hrl_n6m5_s0_f0.5_t0"]
    hargs = draw_trials(spec.search)["hrl"][0]
    atomic_write_json(h.run_dir / "config.json", {"kind": "coordinator", "seed": 1,
                                                  "config": {"name": "n6m5"}, "hyper": hargs})
    atomic_write_json(j.run_dir / "config.json", saved)
    with pytest.raises(ConfigError, match=r"'seed': \(1, 0\)"):
        check_reuse(list(jobs.values()), runs)
    atomic_write_json(h.run_dir / "config.json", {"kind": "coordinator", "seed": 0,
                                                  "config": {"name": "n4m5"}, "hyper": hargs})
    with pytest.raises(ConfigError, match=r"'preset': \('n4m5', 'n6m5'\)"):
        check_reuse(list(jobs.values()), runs)
    # scoring refuses it too, and a cached score made under other rules is not taken
    atomic_write_json(h.run_dir / "config.json", {"kind": "coordinator", "seed": 0,
                                                  "config": {"name": "n6m5"}, "hyper": hargs})
    from amot_mj.sweep.choice import _score_runs

    trials = [x for x in jobs.values() if x.trial is not None]
    for x in trials:
        _score(res / "search" / f"{x.run_dir.name}.json", x, 50.0)
    assert len(_score_runs(spec, trials, runs, res / "search", print, "x")) == len(trials)
    stale = res / "search" / f"{j.run_dir.name}.json"
    d = json.loads(stale.read_text())
    atomic_write_json(stale, {**d, "rules": {**d["rules"], "total_steps": 1}})
    called = []
    import amot_mj.cluster as cluster

    def fake(items, *a, **k):
        called.extend(items)
        return []

    orig, cluster.evaluate_all = cluster.evaluate_all, fake
    try:
        _score_runs(spec, trials, runs, res / "search", lambda *_: None, "x")
    finally:
        cluster.evaluate_all = orig
    assert [i["run"] for i in called] == [str(j.run_dir)]  # scored again, not reused


# ---- time -----------------------------------------------------------------------------------
def test_the_timing_states_the_search_and_the_confirmation_apart(tmp_path):
    import os
    import time

    from amot_mj.sweep.timing import timing_record

    res = tmp_path / "res"
    rows = [{"key": "search/executors_s0_f0.25/k1", "wall_s": 10.0},
            {"key": "search/hrl_n4m6_s0_f0.25_t0", "wall_s": 20.0},
            {"key": "search/confirm/hrl_n4m6_s0_t0", "wall_s": 100.0},
            {"key": "seed0/executors/k1", "wall_s": 40.0},
            {"key": "seed0/maddpg_n4m6", "wall_s": 300.0}]
    atomic_write_json(res / "manifest.json", {"runs": rows})
    old = res / "search" / "hrl_n4m6_s0_f0.25_t0.json"
    atomic_write_json(old, {"wall_s": 4.0})
    os.utime(old, (1.0, 1.0))  # scored by an earlier invocation
    since = time.time() - 1
    atomic_write_json(res / "search" / "hrl_n4m6_s1_f0.25_t0.json", {"wall_s": 3.0})
    atomic_write_json(res / "search" / "confirm" / "hrl_n4m6_s0_t0.json", {"wall_s": 5.0})
    atomic_write_json(res / "search" / "choice.json", {"wall_s": 99.0})  # not a score
    rec = timing_record(res, {"trainings": 400.0}, 2, since,
                        done_before=frozenset({"search/executors_s0_f0.25/k1"}),
                        phases={"search": 30.0, "confirmation": 110.0, "main": 350.0})
    p = rec["phases"]
    assert (p["search"]["sweep_recorded_training_s"], p["search"]["recorded_training_s"]) == (
        30.0, 20.0)
    assert (p["search"]["trainings"], p["search"]["sweep_trainings"]) == (1, 2)
    assert p["confirmation"]["sweep_recorded_training_s"] == 100.0
    assert p["main"]["sweep_recorded_training_s"] == 340.0 and "recorded_scoring_s" not in p["main"]
    assert (p["search"]["recorded_scoring_s"], p["search"]["sweep_recorded_scoring_s"]) == (3.0,
                                                                                             7.0)
    assert p["confirmation"]["recorded_scoring_s"] == 5.0
    assert [p[k]["wall_s"] for k in ("search", "confirmation", "main")] == [30.0, 110.0, 350.0]
    assert timing_record(res, {}, 2, since)["phases"]["search"]["wall_s"] is None


# ---- Table I v2 -----------------------------------------------------------------------------
def test_table1_v2_plans_the_wider_search_and_states_its_cost():
    from amot_mj.sweep.jobs import _sb3_rounded

    spec = load_sweep(V2)
    assert spec.protocol == 2 and spec.validation.episodes == 30
    assert (spec.presets, spec.seeds) == (["n4m5", "n4m6", "n4m7", "n6m5", "n6m6"],
                                          [0, 1, 2, 3, 4])
    trials = draw_trials(spec.search)
    assert {m: len(v) for m, v in trials.items()} == {"hrl": 6, "mappo": 6, "maddpg": 6}
    assert all(0.002 <= t["tau"] <= 0.05 and t["train_every"] in (2, 4, 8)
               for t in trials["maddpg"])
    # every method's space but MADDPG's own two dimensions is Table I's
    v1 = load_sweep(ROOT / "sweeps" / "table1.yaml").search["space"]
    space = spec.search["space"]
    assert space["hrl"] == v1["hrl"] and space["mappo"] == v1["mappo"]
    assert {k: v for k, v in space["maddpg"].items() if k not in ("tau", "train_every")} == \
        v1["maddpg"]

    def steps(j):
        s = j.settings
        if j.trainer == "executor":
            return _sb3_rounded(j.total_steps, s) + s.bc_steps
        if j.trainer == "coordinator":
            return (_sb3_rounded(j.total_steps, s) + s.bc_decisions) * j.per_step
        return j.total_steps

    search = search_jobs(spec, "/r")
    assert len([j for j in search if j.trial]) == 3 * 6 * 2 * 2
    conf = confirm_jobs(spec, "/r", {m: list(range(6)) for m in trials})
    assert len(conf) == 9 and {j.trial["preset"] for j in conf} == {"n4m6"}
    main = plan(spec, "/r", {f"{m}/*": {"trial": 0, "args": v[0]} for m, v in trials.items()})
    assert len(main) == 5 * 7 + 5 * 5 * 5
    header = V2.read_text().split("\nname:")[0]
    for total in (sum(map(steps, search)), sum(map(steps, conf)), sum(map(steps, main))):
        assert f"{total:,}" in header, total
    assert f"{sum(map(steps, search + conf + main)):,}" in header


# ---- end to end -----------------------------------------------------------------------------
@pytest.mark.slow
def test_the_search_with_its_confirmation_runs_end_to_end(tmp_path):
    runs, res = tmp_path / "runs", tmp_path / "res"
    out = subprocess.run([sys.executable, str(ROOT / "scripts" / "sweep.py"), str(SMOKE),
                          "--runs", str(runs), "--results", str(res)], capture_output=True,
                         text=True, cwd=ROOT, timeout=1200)
    assert out.returncode == 0, out.stdout + out.stderr
    spec = load_sweep(SMOKE)
    d = json.loads((res / "search" / "choice.json").read_text())
    assert read_choice(spec, res) == d["choice"] and set(d["choice"]) == {"hrl/*", "maddpg/*"}
    for m in ("hrl", "maddpg"):
        assert all(len(r) == 4 for r in d["search"]["runs"][m])  # 2 presets x 2 seeds
        confirmed = d["confirm"]["trials"][m]
        assert [r["trial"] for r in confirmed] == d["search"]["ranking"][m][:2]
        best = max(confirmed, key=lambda r: (r["full_budget_score"], -r["rank"]))
        assert d["choice"][f"{m}/*"]["trial"] == best["trial"]
    assert len(list((res / "search" / "confirm").glob("*.json"))) == 4
    manifest = json.loads((res / "manifest.json").read_text())["runs"]
    phases = {r["key"]: r["phase"] for r in manifest}
    assert sum(p == "confirmation" for p in phases.values()) == 4
    assert sum(p == "search" for p in phases.values()) == 4 + 24
    assert all(r["state"] == "done" for r in manifest)
    timing = json.loads((res / "timing.json").read_text())["phases"]
    assert timing["search"]["sweep_trainings"] == 28 and timing["confirmation"]["trainings"] == 4
    assert all(timing[k]["wall_s"] > 0 for k in ("search", "confirmation", "main"))
    assert timing["confirmation"]["recorded_scoring_s"] > 0
    assert (res / "table1.json").is_file()
    # a second run retrains and rescores nothing
    out = subprocess.run([sys.executable, str(ROOT / "scripts" / "sweep.py"), str(SMOKE),
                          "--runs", str(runs), "--results", str(res), "--no-report"],
                         capture_output=True, text=True, cwd=ROOT, timeout=600)
    assert out.returncode == 0, out.stderr
    assert "0 to resume, 0 new" in out.stdout and "scoring" not in out.stdout
