"""Every cloner stops by one rule (held-out demonstrations, patience, the best epoch's weights
kept) and records its clone's score before RL beside its teacher's (`amot_mj.train.cloning`)."""

from __future__ import annotations

import csv
import json
import math

import numpy as np
import pytest
import torch

from amot_mj.config import load_config
from amot_mj.train import cloning


@pytest.mark.parametrize("losses,patience,want", [
    ([5, 4, 3, 2.5, 2.4, 2.4, 2.4, 2.4, 2.4, 2.4, 1.0], 5, (10, 5)),  # flat: stops, never sees 1.0
    ([5, 4, 3, 2, 1], 5, (5, 5)),  # still falling at the most epochs: all run, the last kept
    ([1, 2, 3, 4, 5, 6, 7], 3, (4, 1)),  # rising at once: the first epoch kept
    ([1.0, 0.9998, 0.9996, 0.9994, 0.9992, 0.9991, 0.5], 5, (6, 6)),  # < 1e-3 relative is no
    ([3, 2, 2.5, 1.5, 1.6, 1.7, 1.8], 3, (7, 4)),  # progress, yet the lowest loss is kept
    ([2, float("nan"), float("nan"), float("nan")], 2, (3, 1)),
])
def test_the_rule_stops_when_the_heldout_loss_stops_falling(losses, patience, want):
    assert cloning.stopping_epochs(losses, patience) == want


def test_the_rule_restores_the_weights_of_its_best_epoch():
    net = torch.nn.Linear(2, 1)
    heldout = iter([3.0, 1.0, 2.0, 2.0, 2.0, 0.5])
    seen = []

    def train_epoch():
        with torch.no_grad():
            net.weight += 1.0
        seen.append(net.weight.detach().clone())
        return 0.0, None

    rec = cloning.clone_until_converged(net, train_epoch, lambda: (next(heldout), None),
                                        max_epochs=6, patience=3)
    assert (rec["epochs_run"], rec["epoch_kept"], rec["stopped"]) == (5, 2, "converged")
    assert torch.equal(net.weight, seen[1]) and rec["heldout_loss"] == [3, 1, 2, 2, 2]
    assert rec["train_value_mse"] == [] and rec["rule"] == {
        "holdout": 0.1, "min_rel_improvement": 1e-3, "patience": 3, "max_epochs": 6}
    with pytest.raises(ValueError, match="patience"):
        cloning.Stopper(0)


def test_the_heldout_part_is_the_last_tenth():
    assert cloning.holdout_split(20_000) == 18_000 and cloning.holdout_split(10) == 9
    assert cloning.holdout_split(2) == 1 and cloning.holdout_split(3) == 2
    with pytest.raises(ValueError, match="at least 2"):
        cloning.holdout_split(1)


def _executor_demos(n=400):
    from amot_mj.train.imitation import collect_scripted_executor_steps

    cfg = load_config("n4m5", episode_steps=50, executor_targets="coverable")
    return cfg, collect_scripted_executor_steps(cfg, 2, n, seed=0, gamma=0.9, noise=0.3)


def test_a_real_cloning_stops_keeps_its_best_epoch_and_repeats_exactly():
    from stable_baselines3 import PPO

    from amot_mj import threads
    from amot_mj.envs import ExecutorEnv
    from amot_mj.train.imitation import behaviour_clone

    threads.for_training()  # one thread, as every trainer clones
    cfg, (obs, act, ret) = _executor_demos()
    records = []
    for _ in range(2):
        torch.manual_seed(0)
        model = PPO("MlpPolicy", ExecutorEnv(cfg, 2), seed=0, device="cpu",
                    policy_kwargs={"net_arch": [32, 32]})
        rec = behaviour_clone(model.policy, obs, act, ret, lr=3e-2, seed=0)
        with torch.no_grad():  # the weights left are the kept epoch's
            _, log_prob, _ = model.policy.evaluate_actions(torch.as_tensor(obs[360:]),
                                                           torch.as_tensor(act[360:]))
        records.append((rec, -log_prob.mean().item()))
    (rec, after), (again, after2) = records
    h = rec["heldout_loss"]
    assert rec["stopped"] == "converged" and rec["epochs_run"] < cloning.BC_MAX_EPOCHS
    assert (rec["demonstrations"], rec["train_samples"], rec["heldout_samples"]) == (400, 360, 40)
    assert rec["epoch_kept"] == 1 + int(np.argmin(h))
    assert len(h) == len(rec["train_loss"]) == len(rec["heldout_value_mse"]) == rec["epochs_run"]
    assert math.isclose(after, min(h), rel_tol=1e-5), (after, min(h))
    assert min(h) < 0.5 * h[0]  # it learned
    assert rec == again and after == after2  # same seed, same numbers


def _spy(monkeypatch):
    calls = []
    real = cloning.clone_until_converged

    def spy(module, *args, **kw):
        calls.append(type(module).__name__)
        return real(module, *args, **kw)

    monkeypatch.setattr(cloning, "clone_until_converged", spy)
    return calls


def _check_record(run, res, episodes):
    rec = json.loads((run / "bc.json").read_text())
    assert set(cloning.RECORD_FIELDS) <= set(rec), run
    assert res["bc"] == rec and res["bc_epochs_run"] == rec["epochs_run"]  # summary holds it
    assert 1 <= rec["epoch_kept"] <= rec["epochs_run"] <= rec["rule"]["max_epochs"]
    assert len(rec["heldout_loss"]) == rec["epochs_run"]
    b = rec["before_rl"]
    assert b["episodes"] == episodes and b["split"] == "validation"
    assert len(b["clone_per_episode"]) == len(b["teacher_per_episode"]) == episodes
    assert b["seeds"] == [900_000, 900_000 + episodes - 1]
    assert math.isclose(b["gap_points"], 100 * (b["teacher_score"] - b["clone_score"]))
    # the clone scored is the policy the first validation check scores, on the same episodes:
    # an executor by its reward (one camera has no VDM2C), the others by VDM2C
    if b["metric"] == "reward":
        first = json.loads((run / "init.json").read_text())["init_eval_score"]
    else:
        assert b["metric"] == "vdm2c" and 0 <= b["teacher_score"] <= 1
        first = float(list(csv.reader((run / "validation.csv").read_text().splitlines()))[1][1])
    assert math.isclose(first, b["clone_score"], rel_tol=1e-6), (run, first, b)
    return rec


def test_every_cloner_stops_by_the_rule_and_reports_clone_beside_teacher(tmp_path, monkeypatch):
    """The executors, the hrl_bc coordinator and MAPPO + imitation: each calls the rule once
    (a cloner that skipped it fails here), writes bc.json and puts it in its summary."""
    from amot_mj.assets import assets_dir
    from amot_mj.marl.mappo import MAPPOConfig, train_mappo
    from amot_mj.train.phases import train_coordinator, train_executor

    calls = _spy(monkeypatch)
    cfg = load_config("n4m5", episode_steps=20)
    ex = train_executor(cfg, 1, tmp_path / "ex", 64, n_envs=1, eval_episodes=2,
                        hyper={"n_steps": 64, "batch_size": 64, "net_arch": [8], "bc_steps": 120,
                               "bc_epochs": 30, "bc_patience": 2, "bc_eval_episodes": 2},
                        progress=False, checkpoint_every=64, eval_every=64)
    co = train_coordinator(cfg, assets_dir() / "policies" / "executors", tmp_path / "co", 16,
                           n_envs=1, eval_episodes=2,
                           hyper={"n_steps": 16, "batch_size": 16, "hidden": 8, "bc_decisions": 24,
                                  "bc_epochs": 30, "bc_patience": 2, "bc_eval_episodes": 2},
                           progress=False, checkpoint_every=16, eval_every=16)
    mp = train_mappo(cfg, tmp_path / "mp", MAPPOConfig(
        total_steps=80, n_envs=2, rollout=10, hidden=8, bc_steps=40, bc_epochs=30, bc_patience=2,
        bc_eval_episodes=2, eval_every=1000, eval_episodes=2, checkpoint_every=40), progress=False)
    assert calls == ["ActorCriticPolicy", "PairwiseCoordinatorPolicy", "MAPPOAgent"]
    recs = [_check_record(tmp_path / name, res, 2)
            for name, res in (("ex", ex), ("co", co), ("mp", mp))]
    assert [r["demonstrations"] for r in recs] == [120, 24, 40]
    teachers = [r["before_rl"]["teacher"] for r in recs]
    assert "tracker" in teachers[0] and "Oracle" in teachers[1] and "scripted" in teachers[2]
    # the teacher's score is the teacher's own: the scripted team policy on those episodes
    from amot_mj.envs import MultiCameraEnv
    from amot_mj.marl.mappo_imitation import team_vdm2c
    from amot_mj.policies.diagnostic import make_scripted

    env = MultiCameraEnv(cfg.replace(detector="none"))
    teacher = make_scripted(env)
    want = team_vdm2c(env, teacher.act, [900_000, 900_001], lambda s: teacher.reset(seed=s))
    assert recs[2]["before_rl"]["teacher_per_episode"] == want
    # the report tabulates every record
    from amot_mj.train.cloning import read_records, report_table

    table = report_table(read_records(tmp_path))
    assert table.count("\n| ") == 3 and "of 3 scored clones within 1 point" in table
    assert "| ex | the scripted tracker" in table and "reward x 100" in table
    out = tmp_path / "before_rl.md"
    assert _script("clone_report").main(["--runs-dir", str(tmp_path), "--out", str(out)]) == table
    assert out.read_text() == table + "\n"


def _script(name):
    import importlib.util
    import sys
    from pathlib import Path

    path = Path(__file__).resolve().parents[1] / "scripts" / f"{name}.py"
    spec = importlib.util.spec_from_file_location(f"script_{name}", path)
    mod = sys.modules[spec.name] = importlib.util.module_from_spec(spec)  # for its dataclass
    spec.loader.exec_module(mod)
    return mod


def test_the_limits_of_the_team_clone_are_measured_by_one_script(capsys):
    """scripts/clone_limits.py: the scripted team policy cloned from three inputs, each under
    the stopping rule (tiny here; the docs give its numbers at 20,000 steps)."""
    out = _script("clone_limits").main(["--steps", "60", "--hidden", "4"])
    assert list(out["clones"]) == ["local", "local+assignment", "global"]
    for r in out["clones"].values():
        assert 1 <= r["epoch_kept"] <= r["epochs_run"] and 0 <= r["heldout_agreement"] <= 1
    assert "held-out NLL" in capsys.readouterr().out


def test_the_settings_carry_the_same_rule_to_every_cloner():
    from amot_mj.marl.mappo import MAPPOConfig
    from amot_mj.train.settings import CoordinatorSettings, ExecutorSettings, MARLSettings

    for cls in (ExecutorSettings, CoordinatorSettings, MARLSettings):
        s = cls()
        assert (s.bc_epochs, s.bc_patience, s.bc_eval_episodes) == (
            cloning.BC_MAX_EPOCHS, cloning.BC_PATIENCE, cloning.BC_EVAL_EPISODES), cls
        from amot_mj.errors import UsageError

        for field, bad in (("bc_patience", 0), ("bc_eval_episodes", -1)):
            with pytest.raises(UsageError, match=f"--{field.replace('_', '-')}"):
                cls(**{field: bad}).check()
    hp = MAPPOConfig()
    assert (hp.bc_epochs, hp.bc_patience, hp.bc_eval_episodes) == (200, 5, 10)


def test_a_resume_ignores_the_cloning_phase_settings_alone(tmp_path):
    from amot_mj.runtime.run_folders import RunMismatchError, prepare_run

    old = {"kind": "mappo", "hp": {"bc_steps": 40, "bc_epochs": 20, "lr": 1e-3}}
    prepare_run(tmp_path / "r", old, resume=False)
    new = {"kind": "mappo", "hp": {"bc_steps": 40, "bc_epochs": 200, "bc_patience": 5,
                                   "bc_eval_episodes": 10, "lr": 1e-3}}
    prepare_run(tmp_path / "r", new, resume=True)  # the cloning is never repeated
    with pytest.raises(RunMismatchError, match="bc_steps"):
        prepare_run(tmp_path / "r", {**new, "hp": {**new["hp"], "bc_steps": 80}}, resume=True)


def test_the_team_clone_repeats_exactly_with_its_seed(tmp_path):
    from amot_mj.marl.mappo import MAPPOConfig, train_mappo

    cfg = load_config("n4m5", episode_steps=20)
    hp = MAPPOConfig(total_steps=60, n_envs=2, rollout=10, hidden=8, bc_steps=40, bc_epochs=30,
                     bc_patience=2, bc_eval_episodes=1, eval_every=0, checkpoint_every=40)
    runs = [train_mappo(cfg, tmp_path / f"r{i}", hp, progress=False) for i in range(2)]
    first, second = ((tmp_path / f"r{i}" / "bc.json").read_text() for i in range(2))
    assert first == second and runs[0]["bc"] == runs[1]["bc"]
    assert (tmp_path / "r0" / "final" / "policy.pt").read_bytes() == \
        (tmp_path / "r1" / "final" / "policy.pt").read_bytes()
