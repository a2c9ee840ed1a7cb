"""Diagnostic hierarchies (Oracle assignment over trained or scripted executors) and imitation
of the Oracle's assignment before PPO."""

import numpy as np
import pytest
import torch

from amot_mj.config import load_config
from amot_mj.envs import MultiCameraEnv
from amot_mj.evaluate import evaluate, run_episode
from amot_mj.policies import make_policy
from amot_mj.policies.oracle import OracleSolver


@pytest.mark.parametrize("name", ["scripted-oracle-assign", "midrange-oracle-assign",
                                  "hrl-oracle-assign"])
def test_oracle_assignment_is_the_oracles_best_pattern(name):
    env = MultiCameraEnv(load_config("n4m5", episode_steps=12))
    policy = make_policy(name, env)
    solver = OracleSolver(env.sim)
    obs, _ = env.reset(seed=3)
    policy.reset(seed=3)
    for t in range(12):
        if t % env.cfg.coordinator_period == 0:
            met, _ = solver.solve(env.sim.target_pos.copy())
            expect = solver.last_assignment.copy()
        actions = policy.act(obs)
        assert np.array_equal(policy.assignment(), expect)
        # the pattern covers what the Oracle's metrics say
        obs, *_ = env.step(actions)
    assert run_episode(env, make_policy(name, env), 4) == run_episode(env, make_policy(name, env), 4)


def test_pair_rule_gives_each_target_its_widest_pair_in_range():
    from amot_mj import geometry

    env = MultiCameraEnv(load_config("n4m5", episode_steps=12))
    policy = make_policy("scripted-pair-assign", env)
    obs, _ = env.reset(seed=5)
    policy.reset(seed=5)
    policy.act(obs)
    asg = policy.assignment()
    sim, cfg = env.sim, env.cfg
    in_range = geometry.viewing_range(sim.cam_xpos, sim.target_pos) <= cfg.max_range
    tri = np.minimum(geometry.triangulation_angles(sim.cam_xpos, sim.target_pos), np.pi / 2)
    for j in range(sim.m):
        cams = np.flatnonzero(asg[:, j])
        pairs = [(a, b) for a in range(sim.n) for b in range(sim.n)
                 if a != b and in_range[a, j] and in_range[b, j]]
        if pairs:
            assert len(cams) == 2 and in_range[cams, j].all()
            assert np.isclose(tri[cams[0], cams[1], j], max(tri[a, b, j] for a, b in pairs))
        else:
            assert np.array_equal(asg[:, j], in_range[:, j])
    with pytest.raises(Exception, match="scripted tracker"):
        make_policy("scripted-pair-assign", env, path="runs/x")


def test_scripted_oracle_assign_beats_greedy_on_validation():
    cfg = load_config("n4m5", episode_steps=100)
    a = evaluate(cfg, "scripted-oracle-assign", 3, progress=False, split="validation")
    g = evaluate(cfg, "greedy", 3, progress=False, split="validation")
    assert a["vdm2c"]["mean"] > g["vdm2c"]["mean"] and a["split"] == "validation"


def test_behaviour_cloning_learns_the_oracle_assignment():
    from stable_baselines3 import PPO

    from amot_mj.assets import assets_dir
    from amot_mj.envs import CoordinatorEnv
    from amot_mj.policies.hierarchical import ExecutorBank
    from amot_mj.policies.structured import PairwiseCoordinatorPolicy
    from amot_mj.train.imitation import behaviour_clone, collect_oracle_decisions

    cfg = load_config("n4m5", episode_steps=40)
    bank = ExecutorBank.load(assets_dir() / "policies" / "executors", cfg)
    obs, act, ret = collect_oracle_decisions(cfg, bank, 160, seed=0)
    assert obs.shape == (160, 60) and act.shape == (160, 20) and set(np.unique(act)) <= {0, 1}
    assert ret.shape == (160,) and np.isfinite(ret).all()
    again, act2, ret2 = collect_oracle_decisions(cfg, bank, 160, seed=0)
    assert np.array_equal(obs, again) and np.array_equal(act, act2)  # same seed, same data
    assert np.array_equal(ret, ret2)
    model = PPO(PairwiseCoordinatorPolicy, CoordinatorEnv(cfg, bank), seed=0, device="cpu",
                policy_kwargs={"n_cameras": 4, "n_targets": 5, "row_context": True})
    before = (model.policy.predict(obs, deterministic=True)[0] == act).mean()
    v0 = float(((model.policy.predict_values(torch.as_tensor(obs)).flatten().detach().numpy()
                  - ret) ** 2).mean())
    losses = behaviour_clone(model.policy, obs, act, ret, epochs=30, lr=3e-3, patience=30)["policy"]
    after = (model.policy.predict(obs, deterministic=True)[0] == act).mean()
    v1 = float(((model.policy.predict_values(torch.as_tensor(obs)).flatten().detach().numpy()
                  - ret) ** 2).mean())
    assert v1 < 0.5 * v0, (v0, v1)  # the critic is warmed up on the demonstrations' returns
    assert losses[-1] < 0.75 * losses[0]  # starts at 20 ln 2: every bit a coin flip
    assert after > before + 0.1 and after > 0.75, (before, after)


def test_discounted_returns_restart_at_episode_ends():
    from amot_mj.train.imitation import discounted_returns

    r = np.array([1.0, 1.0, 1.0, 2.0, 2.0])
    ends = np.array([False, False, True, False, True])
    got = discounted_returns(r, ends, 0.5)
    assert np.allclose(got, [1.75, 1.5, 1.0, 3.0, 2.0])


def test_executor_cloning_of_the_scripted_tracker():
    from stable_baselines3 import PPO

    from amot_mj.control import ScriptedExecutor
    from amot_mj.envs import ExecutorEnv
    from amot_mj.train.imitation import behaviour_clone, collect_scripted_executor_steps

    cfg = load_config("n4m5", episode_steps=50, executor_targets="coverable")
    obs, act, ret = collect_scripted_executor_steps(cfg, 2, 600, seed=0, gamma=0.9, noise=0.3)
    assert obs.shape == (600, 6) and act.shape == (600,) and ret.shape == (600,)
    # labels are the tracker's action on each recorded observation, even on noisy steps
    teacher = ScriptedExecutor(cfg)
    assert np.array_equal(act, teacher.act(obs.reshape(600, 2, 3), np.ones((600, 2), bool)))
    again = collect_scripted_executor_steps(cfg, 2, 600, seed=0, gamma=0.9, noise=0.3)
    assert all(np.array_equal(a, b) for a, b in zip((obs, act, ret), again, strict=True))
    other = collect_scripted_executor_steps(cfg, 2, 600, seed=1, gamma=0.9, noise=0.3)
    assert not np.array_equal(obs, other[0])
    with pytest.raises(ValueError, match="noise"):
        collect_scripted_executor_steps(cfg, 2, 10, seed=0, gamma=0.9, noise=1.0)
    # the midrange tracker as the teacher: its labels, on the same episodes' seeds
    mid = collect_scripted_executor_steps(cfg, 3, 600, seed=0, gamma=0.9, noise=0.3,
                                          centre="midrange")
    labels = ScriptedExecutor(cfg, "midrange").act(mid[0].reshape(600, 3, 3), np.ones((600, 3), bool))
    assert np.array_equal(mid[1], labels)
    assert not np.array_equal(labels, teacher.act(mid[0].reshape(600, 3, 3), np.ones((600, 3), bool)))
    model = PPO("MlpPolicy", ExecutorEnv(cfg, 2), seed=0, device="cpu")
    before = (model.policy.predict(obs, deterministic=True)[0] == act).mean()
    losses = behaviour_clone(model.policy, obs, act, ret, epochs=40, lr=3e-3)
    after = (model.policy.predict(obs, deterministic=True)[0] == act).mean()
    assert losses["policy"][-1] < 0.5 * losses["policy"][0]
    assert losses["value"][-1] < losses["value"][0]
    assert after > max(before + 0.3, 0.8), (before, after)


def test_frozen_mlp_matches_torch_argmax():
    from stable_baselines3 import DQN, PPO

    from amot_mj.envs import ExecutorEnv
    from amot_mj.policies.hierarchical import FrozenMLP, greedy_actions

    env = ExecutorEnv(load_config("n4m5"), k=3)
    x = np.random.default_rng(0).normal(0, 1.5, (5000, 9)).astype(np.float32)
    for algo, kw in ((PPO, {"net_arch": [32, 16]}),
                     (PPO, {"net_arch": [24], "activation_fn": torch.nn.ReLU}),
                     (DQN, {"net_arch": [32, 32]})):
        policy = algo("MlpPolicy", env, seed=1, device="cpu", policy_kwargs=kw).policy
        fast = FrozenMLP(policy)
        assert np.array_equal(fast.act(x), greedy_actions(policy, x)), algo
        assert np.array_equal(fast.act(x[:1]), greedy_actions(policy, x[:1]))
        with torch.no_grad():  # weights edited in place (as a test that scrambles them does)
            for prm in policy.parameters():
                prm.mul_(-1.5)
        assert np.array_equal(fast.act(x), greedy_actions(policy, x)), "a stale copy"


def test_coordinator_target_reward_averages_to_the_reward():
    from amot_mj.envs import CoordinatorEnv

    env = CoordinatorEnv(load_config("n4m5", episode_steps=40))
    env.reset(seed=5)
    rng = np.random.default_rng(0)
    seen_positive = False
    for _ in range(8):
        _, r, _, _, info = env.step(rng.integers(0, 2, 20).astype(np.int8))
        assert info["target_reward"].shape == (5,)
        assert np.isclose(info["target_reward"].mean(), r)
        seen_positive |= bool(info["target_reward"].max() > 0)
    assert seen_positive
    # case b: nothing assigned and cameras turned away -> every target gets no_cover_reward
    env = CoordinatorEnv(load_config("n4m5", episode_steps=10, max_range=1.0))
    env.reset(seed=0)
    _, r, _, _, info = env.step(np.zeros(20, np.int8))
    assert r == env.cfg.no_cover_reward and np.all(info["target_reward"] == r)


def test_centres_script_reward_prefers_mean_vdm2c_prefers_midrange(tmp_path):
    """The finding behind the midrange teacher (docs/ablations.md, "Mean against midrange centring"), on the first
    validation episode of n4m5: given the Oracle's assignment, eq. 3-5 score the mean tracker
    higher and VDM2C scores the midrange tracker higher."""
    import json
    import subprocess
    import sys
    from pathlib import Path

    root = Path(__file__).resolve().parents[1]
    out = subprocess.run([sys.executable, str(root / "scripts" / "centres.py"), "--presets", "n4m5",
                          "--episodes", "1", "--out", str(tmp_path / "c.json")],
                         capture_output=True, text=True, cwd=root, timeout=300)
    assert out.returncode == 0, out.stderr
    r = json.loads((tmp_path / "c.json").read_text())["presets"]["n4m5"]
    assert r["mean"]["executor_reward"] > r["midrange"]["executor_reward"]
    assert r["midrange"]["vdm2c"] > r["mean"]["vdm2c"]
    assert r["midrange"]["assigned_covered"] > r["mean"]["assigned_covered"]
    bad = subprocess.run([sys.executable, str(root / "scripts" / "centres.py"), "--episodes", "0"],
                         capture_output=True, text=True, cwd=root, timeout=300)
    assert bad.returncode == 2 and "episodes" in bad.stderr
