"""Diagnostic hierarchies (Oracle assignment over trained or scripted executors) and imitation
of the Oracle's assignment before PPO."""

import numpy as np
import pytest

from amot_mj.config import load_config
from amot_mj.envs import MultiCameraEnv
from amot_mj.evaluate import evaluate, run_episode
from amot_mj.policies import make_policy
from amot_mj.policies.oracle import OracleSolver


@pytest.mark.parametrize("name", ["scripted-oracle-assign", "hrl-oracle-assign"])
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
    obs, act = collect_oracle_decisions(cfg, bank, 160, seed=0)
    assert obs.shape == (160, 60) and act.shape == (160, 20) and set(np.unique(act)) <= {0, 1}
    again, act2 = collect_oracle_decisions(cfg, bank, 160, seed=0)
    assert np.array_equal(obs, again) and np.array_equal(act, act2)  # same seed, same data
    model = PPO(PairwiseCoordinatorPolicy, CoordinatorEnv(cfg, bank), seed=0, device="cpu",
                policy_kwargs={"n_cameras": 4, "n_targets": 5, "row_context": True})
    before = (model.policy.predict(obs, deterministic=True)[0] == act).mean()
    losses = behaviour_clone(model.policy, obs, act, epochs=30, lr=3e-3)
    after = (model.policy.predict(obs, deterministic=True)[0] == act).mean()
    assert losses[-1] < 0.75 * losses[0]  # starts at 20 ln 2: every bit a coin flip
    assert after > before + 0.1 and after > 0.75, (before, after)
