"""The smoke sweep end to end on a local Ray: plan, interrupted runs resume, finished sweeps
retrain nothing, and the report (tables, paired CIs, figure, shipped seeds) is written."""

import json
import subprocess
import sys
from pathlib import Path

import pytest

from amot_mj.errors import ConfigError, UsageError
from amot_mj.sweep import draw_trials, load_sweep, plan, read_choice, search_jobs

ROOT = Path(__file__).resolve().parents[1]
SMOKE = ROOT / "sweeps" / "smoke.yaml"


CHOICE = {"hrl/*": {"trial": 1, "args": {"learning_rate": 0.001}},
          "mappo/*": {"trial": 0, "args": {"lr": 0.0005}}}


def test_plan_matches_budgets_and_dependencies(tmp_path):
    spec = load_sweep(SMOKE)
    with pytest.raises(ConfigError, match="choice"):
        plan(spec, tmp_path)  # the main trainings wait for the search
    jobs = {j.key: j for j in plan(spec, tmp_path, CHOICE)}
    assert len(jobs) == 2 * (2 + 2 + 2 + 2)  # seeds x (executors + coordinators + 2 MAPPOs)
    coord = jobs["seed1/coordinator_n6m5"]
    assert coord.deps == ["seed1/executors/k1", "seed1/executors/k2"]
    # the baseline gets exactly the hierarchy's control steps: executors in full + decisions x 5
    ex = 2 * 256  # SB3 rounds each executor's 128 steps up to one rollout of 1 x 256
    assert jobs["seed0/mappo_n4m5"].total_steps == ex + 64 * 5
    assert jobs["seed0/mappo_bc_n4m5"].total_steps == ex + 64 * 5  # demonstrations inside it
    # each job carries its trainer's settings, built and checked as the command line's are
    from amot_mj.train.settings import CoordinatorSettings, MARLSettings

    mappo = jobs["seed1/mappo_n4m5"]
    assert (mappo.trainer, type(mappo.settings)) == ("marl", MARLSettings)
    assert (mappo.settings.seed, mappo.settings.algo, mappo.settings.hidden) == (1, "mappo", 8)
    assert mappo.settings.runs_dir == str(tmp_path / "smoke" / "seed1")
    assert (coord.trainer, type(coord.settings)) == ("coordinator", CoordinatorSettings)
    assert coord.executors == str(tmp_path / "smoke" / "seed1" / "executors")
    # the search's choice sets the searched arguments of every preset's main runs; the variant
    # takes its base method's choice
    assert coord.settings.learning_rate == 0.001
    for key in ("seed0/mappo_n6m5", "seed0/mappo_bc_n6m5"):
        assert jobs[key].settings.lr == 0.0005
    # every learned method keeps its best checkpoint on the same cadence of control steps
    assert jobs["seed0/mappo_n4m5"].settings.eval_every == 200
    assert coord.settings.eval_every == 40  # 200 / coordinator_period
    assert (jobs["seed0/mappo_n4m5"].kind, jobs["seed0/mappo_bc_n4m5"].kind, coord.kind,
            jobs["seed0/executors/k1"].kind) == ("marl:mappo", "marl:mappo+bc", "coordinator",
                                                 "executor:ppo")


def test_demonstrations_count_in_the_matched_budget(tmp_path):
    """With demonstrations in the executors' recipe, 'match' counts them in full, and mappo_bc
    gets as many demonstration steps by default."""
    text = SMOKE.read_text().replace("checkpoint_every: 64, targets: coverable}",
                                     "checkpoint_every: 64, targets: coverable, bc_steps: 300}")
    text = text.replace("bc_steps: 100, ", "")
    f = tmp_path / "s.yaml"
    f.write_text(text)
    spec = load_sweep(f)
    jobs = {j.key: j for j in plan(spec, tmp_path, CHOICE)}
    assert jobs["seed0/mappo_n4m5"].total_steps == 2 * (256 + 300) + 64 * 5
    assert jobs["seed0/mappo_bc_n4m5"].settings.bc_steps == 600
    trials = {j.key: j for j in search_jobs(spec, tmp_path)}
    # a trial at half the budget: executors at half (64 -> one rollout of 256, 150 demos each)
    # plus 32 decisions x 5
    assert trials["search/mappo_n4m5_t0"].total_steps == 2 * (256 + 150) + 32 * 5


def test_search_gives_every_method_the_same_effort(tmp_path):
    spec = load_sweep(SMOKE)
    trials = {j.key: j for j in search_jobs(spec, tmp_path)}
    assert sorted(trials) == ["search/executors/k1", "search/executors/k2", "search/hrl_n4m5_t0",
                              "search/hrl_n4m5_t1", "search/mappo_n4m5_t0", "search/mappo_n4m5_t1"]
    # each trial gets half its method's budget, counted as the main run: the hierarchy's trial
    # trains its own executors at half (64 steps, one SB3 rollout of 256 each) and 32 decisions
    assert trials["search/executors/k1"].total_steps == 64
    assert trials["search/hrl_n4m5_t0"].total_steps == 32
    assert trials["search/hrl_n4m5_t0"].deps == ["search/executors/k1", "search/executors/k2"]
    assert trials["search/mappo_n4m5_t1"].total_steps == 2 * 256 + 32 * 5
    # random search: trial t of every method maps the same draws through its own ranges
    drawn = draw_trials(spec.search)
    assert len(drawn["hrl"]) == len(drawn["mappo"]) == 2
    for h, m in zip(drawn["hrl"], drawn["mappo"], strict=True):
        assert h["learning_rate"] == m["lr"]
        assert h["gamma"] == pytest.approx(m["gamma"] ** 5, rel=1e-3)  # per decision of 5 steps
        assert h["hidden"] == m["hidden"] and 1e-4 <= m["lr"] <= 3e-3
    assert drawn == draw_trials(spec.search)  # the same search every time
    assert trials["search/mappo_n4m5_t1"].settings.lr == drawn["mappo"][1]["lr"]
    assert read_choice(spec, tmp_path) is None


def test_a_made_choice_puts_the_search_on_record(tmp_path):
    from amot_mj.io import atomic_write_json
    from amot_mj.sweep.manifest import manifest_rows
    from amot_mj.sweep.runner import first_stage

    spec, runs, res = load_sweep(SMOKE), tmp_path / "runs", tmp_path / "res"
    trials = search_jobs(spec, runs)
    assert {j.key for j in trials} <= {j.key for j in first_stage(spec, runs, None)}
    drawn = draw_trials(spec.search)
    atomic_write_json(res / "search" / "choice.json", {"sweep": "smoke", "trials": drawn,
                                                       "choice": CHOICE})
    for i, j in enumerate(trials):  # the progress copies a report keeps in git
        short = j.total_steps - 1 if i == 0 else j.total_steps  # the first one fell short
        atomic_write_json(res / "progress" / j.key / "summary.json",
                          {"num_timesteps": short, "wall_s": 2.0 + i})
    choice = read_choice(spec, res)
    stage = first_stage(spec, runs, choice)  # the run folders are gone: no trial retrains
    assert stage and not any(j.key.startswith("search/") for j in stage)
    rows = {r["key"]: r for r in manifest_rows(spec, runs, res)}
    assert rows[trials[0].key]["state"] == "new" and rows[trials[0].key]["wall_s"] is None
    for i, j in enumerate(trials[1:], 1):
        assert (rows[j.key]["state"], rows[j.key]["wall_s"]) == ("done", 2.0 + i)
    assert rows["seed0/mappo_n4m5"]["state"] == "new"  # a main training is not on record
    # the trials on record give each kind its rate before any main training finishes
    from amot_mj.sweep.runner import _recorded_rates

    rates = _recorded_rates(trials, res)
    assert set(rates) == {j.kind for j in trials}
    for kind in rates:  # steps over wall seconds of the summaries on record (the short one too)
        mine = [(i, t) for i, t in enumerate(trials) if t.kind == kind]
        steps = sum(t.total_steps - (i == 0) for i, t in mine)
        assert rates[kind] == pytest.approx(steps / sum(2.0 + i for i, _ in mine))
    # a report is refused for the main trainings only: the search is its choice's record
    from amot_mj.commands.sweep import _check_finished
    from amot_mj.sweep import write_manifest

    write_manifest(spec, runs, res / "manifest.json", res)
    with pytest.raises(UsageError, match="trainings of sweep smoke are not finished") as err:
        _check_finished(spec, res)
    assert "search/" not in str(err.value) and "seed0/" in str(err.value)


def test_an_evaluation_on_file_is_reused_only_for_the_training_it_evaluated(tmp_path):
    from amot_mj.cluster import Runs
    from amot_mj.io import atomic_write_json
    from amot_mj.report.evaluation import on_file, run_fingerprint

    spec, runs = load_sweep(SMOKE), Runs.at(runs=tmp_path / "runs")
    run = tmp_path / "runs" / "smoke" / "seed0"
    atomic_write_json(run / "mappo_n4m5" / "summary.json", {"num_timesteps": 10, "wall_s": 1.0})
    for k in (1, 2):
        atomic_write_json(run / "executors" / f"k{k}" / "summary.json", {"wall_s": float(k)})
    fp = run_fingerprint(runs, spec, "mappo", "n4m5", 0)
    ex = run_fingerprint(runs, spec, "hrl-oracle-assign", "n4m5", 0)  # over the executors
    assert fp and ex and fp != ex and run_fingerprint(runs, spec, "mappo", "n6m5", 0) is None
    assert run_fingerprint(runs, spec, "greedy", "n4m5", None) is None
    f = tmp_path / "eval" / "mappo_n4m5_seed0.json"
    assert not on_file(f, 2, fp)
    atomic_write_json(f, {"episodes": 2, "run_fingerprint": fp})
    assert on_file(f, 2, fp) and not on_file(f, 3, fp)
    atomic_write_json(run / "mappo_n4m5" / "summary.json", {"num_timesteps": 10, "wall_s": 1.5})
    assert not on_file(f, 2, run_fingerprint(runs, spec, "mappo", "n4m5", 0))  # retrained
    atomic_write_json(run / "coordinator_n4m5" / "summary.json", {"wall_s": 3.0})
    hrl = run_fingerprint(runs, spec, "hrl", "n4m5", 0)
    atomic_write_json(run / "executors" / "k2" / "summary.json", {"wall_s": 9.0})
    assert run_fingerprint(runs, spec, "hrl-oracle-assign", "n4m5", 0) != ex
    assert run_fingerprint(runs, spec, "hrl", "n4m5", 0) != hrl  # it acts through them
    atomic_write_json(f, {"episodes": 2})  # a file that does not say what it evaluated
    assert not on_file(f, 2, fp)
    atomic_write_json(f, {"episodes": 2, "run_fingerprint": None})
    assert on_file(f, 2, None)  # an untrained method's


@pytest.mark.parametrize("search,fragment", [
    ("{env_steps: 10, trials: {hrl: [{}], mappo: [{}, {}]}}", "same number"),
    ("{env_steps: 10, trials: {hrl: [{}]}}", "exactly the learned methods"),
    ("{env_steps: 10, trials: {hrl: [{}], mappo: [{}]}, presets: [n6m6]}", "not presets"),
    ("{trials: {hrl: [{}], mappo: [{}]}}", "env_steps"),
    ("{env_steps: 10, trials: {hrl: [{}], mappo: [{}]}, budget: 3}", "unknown search keys"),
    ("{trials: 2, fraction: 0.5}", "space"),
    ("{trials: 2, fraction: 1.5, space: {hrl: {lr: [log, 1, 2]}, mappo: {lr: [log, 1, 2]}}}",
     "fraction"),
    ("{trials: 2, fraction: 0.5, space: {hrl: {lr: [log, 1, 2]}}}", "exactly the learned"),
    ("{trials: 2, fraction: 0.5, space: {hrl: {lr: [log, 2, 1]}, mappo: {lr: [log, 1, 2]}}}",
     "not a valid log range"),
    ("{trials: 2, fraction: 0.5, space: {hrl: {g: [horizon, 0.9, 1.2, 5]}, "
     "mappo: {lr: [log, 1, 2]}}}", "not a valid horizon range"),
    ("{trials: 2, fraction: 0.5, space: {hrl: {c: [times, lr, 2]}, mappo: {lr: [log, 1, 2]}}}",
     "not a valid times range"),
    ("{trials: 2, fraction: 0.5, space: {hrl: {lr: [normal, 1, 2]}, mappo: {lr: [log, 1, 2]}}}",
     "kind in")])
def test_bad_search_sections(tmp_path, search, fragment):
    text = SMOKE.read_text().split("search:")[0] + f"search: {search}\n"
    text += "evaluate: {episodes: 2}\n"
    f = tmp_path / "s.yaml"
    f.write_text(text)
    with pytest.raises(ConfigError, match=fragment):
        load_sweep(f)


@pytest.mark.parametrize("text,fragment", [("name: x\npresets: [n4m5]\nseeds: [0]\n"
                                            "methods: {ppo: {}}\n", "unknown method"),
                                           ("name: x\npresets: [n9q9]\nseeds: [0]\n"
                                            "methods: {}\n", "unknown preset"),
                                           ("name: x\npresets: [n4m5, n8m10]\nseeds: [0]\n"
                                            "methods: {}\n", "n8m10 is refused: it is a held-out"),
                                           ("name: x\nseeds: [0]\nmethods: {}\n", "missing"),
                                           ("name: x\npresets: [n4m5]\nseeds: [0]\n"
                                            "methods: {hrl: {}}\n", "executors")])
def test_bad_sweep_files(tmp_path, text, fragment):
    f = tmp_path / "s.yaml"
    f.write_text(text)
    with pytest.raises(ConfigError, match=fragment):
        load_sweep(f)


def sweep(*args):
    return subprocess.run([sys.executable, str(ROOT / "scripts" / "sweep.py"), str(SMOKE),
                           *map(str, args)], capture_output=True, text=True, cwd=ROOT, timeout=1200)


@pytest.mark.slow
def test_smoke_sweep_resumes_and_skips(tmp_path):
    runs, res = tmp_path / "runs", tmp_path / "res"
    spec = load_sweep(SMOKE)
    jobs = {j.key: j for j in search_jobs(spec, runs)}
    # interrupt one training half way, as a killed run would leave it
    from amot_mj.trainers import run

    j = jobs["search/mappo_n4m5_t0"]
    run(j.trainer, j.to_run(stop_after=600))
    assert j.state() == "partial"
    out = sweep("--runs", runs, "--results", res)
    assert out.returncode == 0, out.stdout + out.stderr
    assert "1 to resume" in out.stdout
    choice = read_choice(spec, res)
    assert set(choice) == {"hrl/*", "mappo/*"}
    scores = json.loads((res / "search" / "scores.json").read_text())["scores"]
    assert len(scores["hrl/n4m5"]) == len(scores["mappo/n4m5"]) == 2
    assert all(job.state() == "done" for job in plan(spec, runs, choice) + list(jobs.values()))
    rows = (j.run_dir / "progress.csv").read_text().splitlines()[1:]
    assert json.loads((j.run_dir / "summary.json").read_text())["num_timesteps"] >= j.total_steps
    assert len(rows) >= 2  # the resumed run appended to the same progress log
    for f in ("table1.md", "table1.json", "fig5.png", "shipped_seeds.json", "manifest.json",
              "vdm2c_vs_rmse.png", "profile.png", "marl_eval.json", "protocol.json",
              "timing.json"):
        assert (res / f).is_file(), f
    timing = json.loads((res / "timing.json").read_text())
    assert set(timing["wall_s"]) == {"trainings", "evaluation", "tables"}
    assert "timing (" in out.stdout and "utilisation of" in out.stdout
    assert timing["evaluations"] > 0 and timing["recorded_training_s"] > 0
    protocol = json.loads((res / "protocol.json").read_text())
    import hashlib

    assert protocol["sweep_sha256"] == hashlib.sha256(SMOKE.read_bytes()).hexdigest()
    table = json.loads((res / "table1.json").read_text())
    assert table["split"] == "test" and (res / "test" / "hrl_n4m5_seed0.json").is_file()
    everything = {"greedy", "scripted", "hrl", "mappo", "mappo_bc", "oracle"}
    assert set(table["results"]["n6m5"]["rmse"]) == everything
    assert "RMSE (m)" in (res / "table1.md").read_text()
    assert set(table["results"]["n4m5"]["paired"]) == everything - {"hrl"}
    assert set(table["results"]["n4m5"]["development"]) == everything
    assert set(table["aggregates"]["poi"]) == everything - {"hrl"}
    from amot_mj.report import DIAGNOSTICS, best_seeds

    assert set(table["results"]["n6m5"]["diagnostics"]) <= set(DIAGNOSTICS)
    marl_eval = json.loads((res / "marl_eval.json").read_text())["amot_mj"]
    assert sorted(marl_eval["n4m5"]["mappo_bc"]) == ["run_0", "run_1"]
    assert (res / "progress" / "seed1" / "coordinator_n6m5" / "progress.csv").is_file()
    # the best-validation seed of each (method, preset) ships, and loads like any shipped policy
    dest = tmp_path / "assets"
    out = subprocess.run([sys.executable, str(ROOT / "scripts" / "ship_policies.py"), "--sweep",
                          str(SMOKE), "--runs-dir", str(runs), "--results", str(res), "--dest",
                          str(dest)], capture_output=True, text=True, cwd=ROOT, timeout=600)
    assert out.returncode == 0, out.stdout + out.stderr
    # from the storage (the same folders as a file:// URI), the same bytes ship
    via = tmp_path / "assets_from_storage"
    out = subprocess.run([sys.executable, str(ROOT / "scripts" / "ship_policies.py"), "--sweep",
                          str(SMOKE), "--storage", runs.as_uri(), "--runs-dir",
                          str(tmp_path / "nowhere"), "--results", str(res), "--dest", str(via)],
                         capture_output=True, text=True, cwd=ROOT, timeout=600)
    assert out.returncode == 0, out.stdout + out.stderr
    weights = sorted(p.relative_to(dest) for p in dest.rglob("*.pt"))
    assert weights and weights == sorted(p.relative_to(via) for p in via.rglob("*.pt"))
    assert all((via / w).read_bytes() == (dest / w).read_bytes() for w in weights)
    record = json.loads((dest / "SHIPPED.json").read_text())["sweeps"]["smoke"]
    # the sweep's own record: the seeds with the best validation scores, recomputed from the
    # validation files, and the shipped weights are those runs' best checkpoints
    own = {f"{m}/{p}": s for (m, p), s in best_seeds(spec, res).items()}
    assert record["sweep"] == "smoke" and record["seeds"] == own
    for key, seed in own.items():
        method, preset = key.split("/")
        if method.startswith("mappo"):
            shipped = (dest / method / preset / "policy.pt").read_bytes()
            run_best = runs / "smoke" / f"seed{seed}" / f"{method}_{preset}" / "best" / "policy.pt"
            assert shipped == run_best.read_bytes(), key
    from amot_mj.config import load_config
    from amot_mj.envs import MultiCameraEnv
    from amot_mj.policies import make_policy

    for preset in ("n4m5", "n6m5"):
        env = MultiCameraEnv(load_config(preset, episode_steps=5))
        for method in ("hrl", "mappo", "mappo_bc"):
            make_policy(method, env, path=dest / method / preset)
    # a second run of the finished sweep retrains nothing and rewrites no checkpoint
    stamps = {p: p.stat().st_mtime_ns for p in runs.rglob("checkpoints/*")}
    out = sweep("--runs", runs, "--results", res, "--no-report")
    assert out.returncode == 0, out.stderr
    assert "0 to resume, 0 new" in out.stdout
    assert stamps == {p: p.stat().st_mtime_ns for p in runs.rglob("checkpoints/*")}


def test_timing_counts_recorded_task_time_against_wall_time_and_cores(tmp_path):
    import os
    import time

    from amot_mj.sweep.timing import timing_record, write_timing

    res = tmp_path / "res"
    (res / "test").mkdir(parents=True)
    (res / "val").mkdir()
    (res / "manifest.json").write_text(json.dumps({"runs": [
        {"key": "a", "wall_s": 100.0}, {"key": "b", "wall_s": 200.0}, {"key": "c",
                                                                       "wall_s": None}]}))
    old = res / "val" / "old.json"
    old.write_text(json.dumps({"wall_s": 1000.0}))
    os.utime(old, (1.0, 1.0))  # written by an earlier invocation: not this one's time
    since = time.time() - 1
    for name in ("x", "y"):
        (res / "test" / f"{name}.json").write_text(json.dumps({"wall_s": 5.0}))
    wall = {"trainings": 200.0, "evaluation": 10.0, "tables": 3.0}
    rec = timing_record(res, wall, 2, since)
    assert rec["recorded_training_s"] == 300.0 and rec["trainings"] == 2
    assert rec["recorded_evaluation_s"] == 10.0 and rec["evaluations"] == 2
    u = rec["utilisation"]
    assert u["trainings"] == 0.75 and u["evaluation"] == 0.5
    assert u["trainings_and_evaluation"] == pytest.approx(310 / 420)
    assert rec["wall_total_s"] == 213.0
    again = timing_record(res, wall, 2, since, trained=False)  # --no-train: evaluation only
    assert again["utilisation"]["trainings"] is None
    assert again["utilisation"]["trainings_and_evaluation"] == 0.5
    path, line = write_timing(res, wall, 2, since)
    assert json.loads(path.read_text()) == rec and "trainings 75%" in line
    rerun = timing_record(res, wall, 2, since, done_before=frozenset({"b"}))  # b: skipped
    assert rerun["recorded_training_s"] == 100.0 and rerun["utilisation"]["trainings"] == 0.25


def test_shipping_with_a_missing_run_changes_nothing_and_names_the_file(tmp_path, capsys):
    """Every file the chosen seeds need is checked before the first copy: a missing one is
    named relative to the runs (never a temporary folder), and the destination stays as it
    was, with and without --storage."""
    sys.path.insert(0, str(ROOT / "scripts"))
    import ship_policies

    runs = tmp_path / "runs"
    chosen = {"hrl/n4m5": 1, "mappo/n4m5": 0, "mappo_bc/n6m5": 1}
    for rel in ("smoke/seed1/coordinator_n4m5/best", "smoke/seed1/executors/k1/best",
                "smoke/seed1/executors/k2/best", "smoke/seed0/mappo_n4m5/best"):
        (runs / rel).mkdir(parents=True)
        for ext in (".pt", ".json"):
            (runs / rel / f"policy{ext}").write_bytes(b"weights")
    (runs / "smoke/seed1/coordinator_n4m5/config.json").write_text('{"config": {}}')
    res = tmp_path / "res"
    res.mkdir()
    (res / "shipped_seeds.json").write_text(json.dumps(chosen))
    dest = tmp_path / "dest"
    (dest / "mappo" / "n4m5").mkdir(parents=True)
    (dest / "mappo" / "n4m5" / "policy.pt").write_bytes(b"old")
    for sweep in ("smoke", "other"):  # executors shipped before, by this sweep and another
        (dest / f"executors_{sweep}" / "seed7").mkdir(parents=True)
        (dest / f"executors_{sweep}" / "seed7" / "k1.pt").write_bytes(b"old")
    earlier = {"hrl/n4m5": 2, "hrl/n6m6": 0}  # another sweep shipped n4m5, which this replaces
    (dest / "SHIPPED.json").write_text(json.dumps({"sweeps": {"earlier": {
        "sweep": "earlier", "sweep_file": "sweeps/earlier.yaml", "seeds": earlier},
        "gone": {"sweep": "gone", "sweep_file": "sweeps/gone.yaml", "seeds": {"mappo/n4m5": 3}}}}))
    before = sorted(p.relative_to(dest) for p in dest.rglob("*"))
    lacks = (r"lacks 2 file\(s\) the shipped seeds need: smoke/seed1/mappo_bc_n6m5/final/"
             r"policy.pt, smoke/seed1/mappo_bc_n6m5/final/policy.json; .*nothing was shipped")
    for where, match in ((["--runs-dir", str(runs)], lacks),
                         (["--storage", runs.as_uri()], "has no run folder smoke/seed1/mappo_bc")):
        with pytest.raises(UsageError, match=match) as err:
            ship_policies.main(["--sweep", str(SMOKE), "--results", str(res), "--dest",
                                str(dest), *where])
        assert "amot-ship-" not in str(err.value)
        assert sorted(p.relative_to(dest) for p in dest.rglob("*")) == before
        assert (dest / "mappo" / "n4m5" / "policy.pt").read_bytes() == b"old"
    for ext in (".pt", ".json"):  # once the run is there, everything ships
        (runs / "smoke/seed1/mappo_bc_n6m5/best").mkdir(parents=True, exist_ok=True)
        (runs / "smoke/seed1/mappo_bc_n6m5/best" / f"policy{ext}").write_bytes(b"new")
    good = (runs / "smoke/seed1/coordinator_n4m5/config.json").read_text()
    (runs / "smoke/seed1/coordinator_n4m5/config.json").write_text('{"x": 1}')  # broken
    with pytest.raises(Exception, match="config"):
        ship_policies.main(["--sweep", str(SMOKE), "--results", str(res), "--dest", str(dest),
                            "--runs-dir", str(runs)])
    assert sorted(p.relative_to(dest) for p in dest.rglob("*")) == before
    (runs / "smoke/seed1/coordinator_n4m5/config.json").write_text(good)
    ship_policies.main(["--sweep", str(SMOKE), "--results", str(res), "--dest", str(dest),
                        "--runs-dir", str(runs)])
    assert (dest / "mappo" / "n4m5" / "policy.pt").read_bytes() == b"weights"
    assert (dest / "hrl" / "n4m5" / "coordinator.pt").is_file()
    assert sorted(p.name for p in (dest / "executors_smoke").iterdir()) == ["seed1"]
    assert (dest / "executors_other" / "seed7" / "k1.pt").is_file()  # another sweep's: kept
    record = json.loads((dest / "SHIPPED.json").read_text())["sweeps"]
    assert record["smoke"]["seeds"] == chosen
    # each file is named by the sweep that shipped it last: what smoke replaced leaves the others
    assert record["earlier"]["seeds"] == {"hrl/n6m6": 0} and "gone" not in record


def test_copied_run_configs_hold_no_machine_path():
    """config.json copied into the results names run folders as <runs>/<sweep>/..., wherever
    the runs lived (a local folder or a node's scratch folder); anything else is unchanged,
    and a file with nothing to change keeps its bytes."""
    from amot_mj.report.evaluation import portable_config

    cfg = {"config": {"seed": 3, "note": "/etc/table1/x"},
           "run_dir": "/data/table1/runs/table1/seed0/mappo_n4m5",  # the root holds the name too
           "executors": "/tmp/amot-scratch-1/table1/seed0/executors", "paths": ["/a/table1/search/t0"]}
    out = json.loads(portable_config(json.dumps(cfg).encode(), "table1"))
    assert out["run_dir"] == "<runs>/table1/seed0/mappo_n4m5"
    assert out["executors"] == "<runs>/table1/seed0/executors"
    assert out["paths"] == ["<runs>/table1/search/t0"] and out["config"]["seed"] == 3
    assert out["config"]["note"] == "/etc/table1/x"  # not a run folder of the sweep
    text = {"text": "the policy from --path /tmp/s/eval-1/table1/search/t0: /tmp/s/eval-1/table1/"
                    "search/t0/best/policy.pt, training seed 0; executors /etc/table1/x"}
    assert json.loads(portable_config(json.dumps(text).encode(), "table1"))["text"] == (
        "the policy from --path <runs>/table1/search/t0: <runs>/table1/search/t0/best/policy.pt, "
        "training seed 0; executors /etc/table1/x")  # inside a sentence too
    same = json.dumps({"run_dir": "runs/table1/seed0"}).encode()
    assert portable_config(same, "table1") == same and portable_config(b"{not", "t") == b"{not"
    homes = ('"/work/', '"/home/', '"/tmp/', '"/Users/', '"/root/')
    committed = [f for f in (ROOT / "results").rglob("*.json")
                 if any(h in f.read_text() for h in homes)]
    assert not committed, committed[:3]


def test_evaluations_are_handed_over_as_they_finish(tmp_path):
    """An evaluation batch that fails part-way has already handed over what finished before
    the failure (the report and the search write each result as it is handed over): a fresh
    local Ray of one CPU runs the tasks in the order they were submitted, the third one fails."""
    import ray

    from amot_mj.cluster import Runs, evaluate_all
    from amot_mj.cluster.session import _DEFAULTS, set_defaults

    if ray.is_initialized():
        pytest.skip("a Ray session is already running: the one-CPU session cannot be started")

    item = {"method": "greedy", "preset": "n4m5", "episodes": 1, "split": "evaluation",
            "episode_steps": 10, "run": None, "executors": None}
    bad = {**item, "method": "mappo", "run": str(tmp_path / "no_such_run")}
    got, saved = [], dict(_DEFAULTS)
    set_defaults(max_parallel=1)
    try:
        with pytest.raises(Exception, match="no_such_run"):
            evaluate_all([item, {**item, "episodes": 2}, bad], Runs.coerce(tmp_path),
                         log=lambda *a: None, on_result=lambda i, r: got.append((i, r["episodes"])))
    finally:
        set_defaults(**saved)
    assert got == [(0, 1), (1, 2)]


def test_a_report_refuses_unfinished_trainings(tmp_path):
    """--no-train over runs that are not all finished is refused before anything is evaluated
    (a partial run's best checkpoint is not what its training would keep)."""
    from amot_mj.commands.sweep import main

    with pytest.raises(UsageError, match=r"trainings of sweep smoke are not finished .*"
                                         r"seed0/executors/k1 \(new\).*without --no-train"):
        main([str(SMOKE), "--runs", str(tmp_path / "runs"), "--results", str(tmp_path / "res"),
              "--no-train"])
    assert not (tmp_path / "res" / "protocol.json").exists()
    assert not list((tmp_path / "res").glob("*/*.json"))  # nothing evaluated


# ---- a training runs inside its Ray task's process (here: the task called directly) ----
def _job(runs_dir, trainer="marl", steps=200, preset="n4m5", **args):
    from amot_mj.sweep import Job, make_settings

    sdir = Path(runs_dir) / "t" / "seed0"
    if trainer == "marl":
        fixed = {"algo": "mappo", "preset": preset, "runs_dir": str(sdir),
                 "run_name": f"mappo_{preset}", "total_steps": steps, "seed": 0}
        args = {"n_envs": 2, "hidden": 8, "eval_every": steps, "eval_episodes": 1,
                "checkpoint_every": steps, "set": ["episode_steps=20"], **args}
        run = f"mappo_{preset}"
    else:
        fixed = {"k": [1], "runs_dir": str(sdir), "run_name": "executors",
                 "total_steps": steps, "seed": 0}
        args = {"n_envs": 1, "net_arch": [8], "episode_steps": 20, "eval_episodes": 1,
                "eval_every": steps, "checkpoint_every": steps, **args}
        run = "executors/k1"
    return Job(f"seed0/{run}", trainer, make_settings(trainer, fixed, args, "test"), sdir / run,
               steps)


def test_a_task_trains_in_its_own_process_and_logs_there(tmp_path, capfd):
    from amot_mj.cluster import USER_ERROR, Runs, train_task
    from amot_mj.runtime.stop import stop_requested

    runs = Runs.coerce(tmp_path / "runs")
    job = _job(runs.local)
    res = train_task(job, runs)
    print("after the training")
    out = capfd.readouterr()
    assert res["rc"] == 0 and res["steps"] == 200 and res["wall_s"] > 0, res
    assert job.state() == "done" and "mappo n4m5 ->" in res["tail"]
    log = (job.run_dir.parent / "logs" / "mappo_n4m5.log").read_text()
    assert "mappo n4m5 ->" in log  # the training's output is in its log, not this process's
    assert "mappo n4m5 ->" not in out.out + out.err and "after the training" in out.out
    assert not stop_requested()
    # a user error raised by the trainer: its one line in the log's tail, the user error status
    bad = _job(runs.local, preset="n4m5-occ", backend="warp")
    res = train_task(bad, runs)
    assert res["rc"] == USER_ERROR, res
    assert res["tail"].splitlines()[-1] == ("error: --backend warp does not model occluders "
                                           "(preset n4m5-occ); use --backend native")


def test_a_superseded_attempt_stops_its_training(tmp_path, monkeypatch):
    """Another attempt claiming the run (`Superseded` on an upload) stops the training at its
    next rollout: the task returns long before the budget, and its scratch folder is gone."""
    import time

    from amot_mj.cluster import SUPERSEDED, Runs, train_task
    from amot_mj.runtime.stop import stop_requested
    from amot_mj.storage import Superseded

    def claimed(self):
        raise Superseded("another attempt owns the run")

    monkeypatch.setattr("amot_mj.storage.Mirror.tick", claimed)
    runs = Runs.at(storage=tmp_path / "store", scratch=tmp_path / "scratch", upload_every=0.1)
    job = _job(Path("."), steps=10_000_000)  # planned relative to the storage root
    t0 = time.perf_counter()
    res = train_task(job, runs)
    assert res["rc"] == SUPERSEDED and time.perf_counter() - t0 < 120, res
    assert list((tmp_path / "scratch").iterdir()) == [] and not stop_requested()
    assert not (tmp_path / "store" / "t" / "seed0" / "mappo_n4m5" / "summary.json").exists()


@pytest.mark.slow
def test_two_trainings_in_one_process_give_what_each_gives_alone(tmp_path):
    """A sweep's worker process runs one training after another: with the same seed, the second
    gives the same progress log (less its wall times) and the same weights as the first, whatever
    ran between them and whatever global state it left."""
    import numpy as np
    import torch

    from amot_mj.cluster import Runs, train_task

    def curve(run_dir):
        rows = [r.split(",") for r in (run_dir / "progress.csv").read_text().splitlines()]
        return [r[:1] + r[2:] for r in rows]  # every column but wall_s

    for trainer, steps in (("marl", 400), ("executor", 256)):
        got = []
        for i in range(2):
            runs = Runs.coerce(tmp_path / f"{trainer}{i}")
            job = _job(runs.local, trainer, steps)
            assert train_task(job, runs)["rc"] == 0
            weights = torch.load(job.run_dir / "final" / "policy.pt", weights_only=False)
            got.append((curve(job.run_dir), weights))
            torch.manual_seed(123)  # what another training might leave behind
            np.random.seed(7)
            torch.set_num_threads(2)
            torch.rand(5)
        (c0, w0), (c1, w1) = got
        assert len(c0) > 2 and c0 == c1, trainer
        flat = lambda w: {k: v for k, v in _tensors(w)}  # noqa: E731
        assert flat(w0).keys() == flat(w1).keys()
        assert all(torch.equal(flat(w0)[k], flat(w1)[k]) for k in flat(w0)), trainer


def _tensors(obj, prefix=""):
    import torch

    if isinstance(obj, torch.Tensor):
        yield prefix, obj
    elif isinstance(obj, dict):
        for k, v in obj.items():
            yield from _tensors(v, f"{prefix}/{k}")


def test_a_task_whose_working_directory_was_removed_enters_it_again(tmp_path):
    """Ray nodes on one machine share the unpacked code folder, and a node that stops or starts
    may replace it under a running worker: the task enters the folder again (by its name) before
    it imports, so a lazy import does not fail with a bare ENOENT; a command line run in a removed
    folder says so."""
    code = f"""
import os, shutil, sys
sys.path.insert(0, {str(ROOT)!r})
from amot_mj.cluster import tasks
gone = {str(tmp_path / 'gone')!r}
os.makedirs(gone)
os.chdir(gone)
shutil.rmtree(gone)
import pkgutil
def importer():  # what pkgutil.extend_path (mujoco's __init__) asks for the relative entry
    sys.path_importer_cache.pop('', None)
    return pkgutil.get_importer('')
try:
    importer()
    raise SystemExit('a removed working directory did not fail the import')
except FileNotFoundError as err:
    assert err.filename is None
from amot_mj.cli import run_main
def main(argv):
    raise FileNotFoundError(2, 'No such file or directory')
assert run_main(main) == 2
tasks._usable_cwd()
assert os.getcwd() == str(tasks.SOURCE), os.getcwd()
assert importer() is not None
print('ok')
"""
    out = subprocess.run([sys.executable, "-c", code],
                         capture_output=True, text=True, timeout=120, cwd=ROOT)
    assert out.returncode == 0 and out.stdout.strip() == "ok", out.stderr
    assert "working directory was removed" in out.stderr and "cd" in out.stderr


def test_a_sweep_trains_generalists_over_the_training_layouts(tmp_path):
    """``train-layouts`` (the training distribution) as a sweep's preset: the coordinator with
    the entity policy and MAPPO (which a layout distribution takes to its generalist) train
    over it, over executors for up to 10 targets; a held-out layout is still refused."""
    text = """name: generalists
presets: [train-layouts]
seeds: [0]
executors:
  k: [1, 9, 10]
  total_steps: 128
  args: {n_envs: 1, net_arch: [8], episode_steps: 40, eval_episodes: 1, eval_every: 128,
         checkpoint_every: 64, targets: coverable}
methods:
  hrl:
    total_steps: 64
    args: {n_envs: 1, n_steps: 32, batch_size: 32, checkpoint_every: 32, policy: entity,
           hidden: 8, heads: 2}
  mappo:
    total_steps: match
    args: {n_envs: 2, hidden: 8, heads: 2, checkpoint_every: 200, critic_blocks: 0, epochs: 2}
validation: {every: 200, episodes: 1}
evaluate: {episodes: 2, val_episodes: 1, episode_steps: 20}
"""
    f = tmp_path / "g.yaml"
    f.write_text(text)
    jobs = {j.key: j for j in plan(load_sweep(f), tmp_path)}
    coord, mappo = jobs["seed0/coordinator_train-layouts"], jobs["seed0/mappo_train-layouts"]
    assert coord.settings.policy == "entity" and coord.settings.preset == "train-layouts"
    assert coord.deps == [f"seed0/executors/k{k}" for k in (1, 9, 10)]
    assert (mappo.settings.critic_blocks, mappo.settings.epochs) == (0, 2)
    f.write_text(text.replace("presets: [train-layouts]", "presets: [n8m10]"))
    with pytest.raises(ConfigError, match="n8m10 is refused: it is a held-out layout"):
        load_sweep(f)
