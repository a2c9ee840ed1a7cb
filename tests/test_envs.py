import math

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env as gym_check_env
from pettingzoo.test import parallel_api_test
from stable_baselines3.common.env_checker import check_env as sb3_check_env

import amot_mj
from amot_mj.config import load_config
from amot_mj.envs import CoordinatorEnv, ExecutorEnv, MultiCameraEnv
from amot_mj.envs.coordinator import coordinator_reward
from amot_mj.envs.executor import executor_reward

SHORT = {"episode_steps": 40}


@pytest.mark.parametrize("make", [lambda: ExecutorEnv(load_config("n4m5", **SHORT), k=2),
                                  lambda: CoordinatorEnv(load_config("n4m5", **SHORT))])
def test_gymnasium_and_sb3_checks(make):
    gym_check_env(make(), skip_render_check=True)
    sb3_check_env(make(), warn=True)


@pytest.mark.parametrize(("env_id", "kwargs", "cls", "size"), [
    ("amot_mj/Executor-v0", {"k": 2}, ExecutorEnv, 6),
    ("amot_mj/Coordinator-v0", {}, CoordinatorEnv, 60)])
def test_registered_ids(env_id, kwargs, cls, size):
    env = gym.make(env_id, cfg="n4m5", **kwargs)
    assert type(env.unwrapped) is cls
    obs, _ = env.reset(seed=0)
    assert obs.shape == (size,) and env.observation_space.contains(obs)
    env.close()


def test_parallel_api():
    parallel_api_test(MultiCameraEnv(load_config("n4m5", **SHORT)), num_cycles=60)


def test_public_api_example():
    cfg = amot_mj.load_config("n4m5", episode_steps=20)
    env = amot_mj.MultiCameraEnv(cfg)
    policy = amot_mj.make_policy("greedy", env)
    obs, infos = env.reset(seed=0)
    policy.reset(seed=0)
    steps = 0
    while env.agents:
        obs, rewards, terms, truncs, infos = env.step(policy.act(obs))
        steps += 1
        info = infos["cam0"]
        assert info["coverage_matrix"].shape == (4, 5) and info["coverage_matrix"].dtype == bool
        assert rewards["cam1"] == info["vdm2c"]
        for agent in infos:
            assert set(infos[agent]) >= {"vdm2c", "m2c", "coverage", "coverage_matrix"}
    assert steps == 20 and all(truncs.values()) and not any(terms.values())
    assert env.model.ncam == 5 and env.data.qpos.shape == (8,)
    assert env.state().shape == (4 * 5 * 3,)


def rollout_multi(seed, actions_seed=0, steps=50):
    env = MultiCameraEnv(load_config("n4m6", episode_steps=steps))
    obs, _ = env.reset(seed=seed)
    rng = np.random.default_rng(actions_seed)
    trace = [env.state()]
    while env.agents:
        a = {ag: int(x) for ag, x in zip(env.agents, rng.integers(0, 9, size=4), strict=False)}
        obs, r, _, _, infos = env.step(a)
        trace += [env.state(), env.data.qpos.copy(), np.array([r["cam0"]])]
    return np.concatenate([t.ravel() for t in trace])


def test_determinism_multi_camera():
    a, b = rollout_multi(3), rollout_multi(3)
    assert np.array_equal(a, b)  # bit for bit
    assert not np.array_equal(a, rollout_multi(4))


@pytest.mark.parametrize("make", [lambda: ExecutorEnv(load_config("n4m5", **SHORT), k=3),
                                  lambda: CoordinatorEnv(load_config("n4m5", **SHORT))])
def test_determinism_gym_envs(make):
    def run(seed):
        env = make()
        obs, _ = env.reset(seed=seed)
        env.action_space.seed(0)
        out = [obs]
        for _ in range(6):
            obs, r, *_ = env.step(env.action_space.sample())
            out += [obs, np.array([r]), env.data.qpos.copy()]
        return np.concatenate([o.ravel() for o in out])
    assert np.array_equal(run(5), run(5))
    assert not np.array_equal(run(5), run(6))


def test_reset_randomises():
    env = MultiCameraEnv(load_config("n4m5"))
    env.reset(seed=0)
    p0 = env.sim.target_pos.copy()
    env.reset(seed=1)
    assert not np.allclose(p0, env.sim.target_pos)


@pytest.mark.parametrize("bad,err,msg", [
    ({"cam0": 9, "cam1": 4, "cam2": 4, "cam3": 4}, ValueError, "outside 0..8"),
    ({"cam0": -1, "cam1": 4, "cam2": 4, "cam3": 4}, ValueError, "outside 0..8"),
    ({"cam0": 2.0, "cam1": 4, "cam2": 4, "cam3": 4}, TypeError, "must be an integer"),
    ({"cam0": float("nan"), "cam1": 4, "cam2": 4, "cam3": 4}, TypeError, "must be an integer"),
    ({"cam0": "4", "cam1": 4, "cam2": 4, "cam3": 4}, TypeError, "must be an integer"),
    ({"cam0": True, "cam1": 4, "cam2": 4, "cam3": 4}, TypeError, "must be an integer"),
    ({"cam0": 4, "cam1": 4, "cam2": 4}, ValueError, r"missing \['cam3'\]"),
    ({"cam0": 4, "cam1": 4, "cam2": 4, "cam3": 4, "cam9": 4}, ValueError, r"unknown \['cam9'\]"),
    ([4, 4, 4, 4], TypeError, "must be a dict"),
])
def test_bad_multi_camera_actions(bad, err, msg):
    env = MultiCameraEnv(load_config("n4m5"))
    env.reset(seed=0)
    with pytest.raises(err, match=msg):
        env.step(bad)


def test_numpy_int_actions_accepted_and_step_after_end_raises():
    env = MultiCameraEnv(load_config("n4m5", episode_steps=1))
    env.reset(seed=0)
    env.step({a: np.int64(4) for a in env.agents})
    with pytest.raises(RuntimeError, match="reset"):
        env.step({"cam0": 4})


def test_bad_executor_and_coordinator_actions():
    env = ExecutorEnv(load_config("n4m5"), k=1)
    env.reset(seed=0)
    with pytest.raises(ValueError, match="outside 0..8"):
        env.step(12)
    with pytest.raises(TypeError):
        env.step(np.float32(np.nan))
    with pytest.raises(ValueError, match="k="):
        ExecutorEnv(load_config("n4m5"), k=0)
    coord = CoordinatorEnv(load_config("n4m5"))
    coord.reset(seed=0)
    with pytest.raises(ValueError, match="shape"):
        coord.step(np.ones(7, dtype=np.int8))
    with pytest.raises(ValueError, match="0 or 1"):
        coord.step(np.full(20, 2, dtype=np.int8))
    with pytest.raises(TypeError, match="binary"):
        coord.step(np.full(20, np.nan))
    with pytest.raises(TypeError, match="ExecutorPolicy"):
        CoordinatorEnv(load_config("n4m5"), executor=object())


def test_executor_reward_hand_computed():
    cfg = load_config("n4m5")
    terms = executor_reward(np.radians([15.0]), np.radians([0.0]), 2, cfg)
    assert terms["reward_h"] == pytest.approx(0.5)
    assert terms["reward_v"] == pytest.approx(1.0)
    assert terms["reward_cost"] == pytest.approx(-0.02)
    assert terms["reward"] == pytest.approx(1.48)
    # two targets: one outside horizontally (-1), one at half the vertical FoV
    terms = executor_reward(np.radians([40.0, 0.0]), np.radians([0.0, 16.875 / 2]), 0, cfg)
    assert terms["reward_h"] == pytest.approx((-1 + 1) / 2)
    assert terms["reward_v"] == pytest.approx((1 + 0.5) / 2)
    assert terms["reward"] == pytest.approx(0.75)


def test_executor_cover_bonus_adds_the_covered_share():
    cfg = load_config("n4m5", executor_cover_bonus=2.0)
    yaw, pitch = np.radians([40.0, 0.0]), np.radians([0.0, 16.875 / 2])
    terms = executor_reward(yaw, pitch, 0, cfg, np.array([False, True]))
    assert terms["reward_cover"] == pytest.approx(2.0 * 0.5)
    assert terms["reward"] == pytest.approx(0.75 + 1.0)
    with pytest.raises(ValueError, match="covered"):
        executor_reward(yaw, pitch, 0, cfg)
    # the default (docs/design.md: eq. 3-5 alone) has no such term
    assert "reward_cover" not in executor_reward(yaw, pitch, 0, load_config("n4m5"),
                                                 np.array([False, True]))
    env = ExecutorEnv(load_config("n4m5", executor_cover_bonus=2.0, **SHORT), k=3)
    env.reset(seed=0)
    env.action_space.seed(2)
    for _ in range(30):
        _, r, _, _, info = env.step(env.action_space.sample())
        assert info["reward_cover"] == pytest.approx(2.0 * env.geometry.covered[0].mean())
        assert r == pytest.approx(info["reward_h"] + info["reward_v"] + info["reward_cost"]
                                  + info["reward_cover"], abs=1e-12)


def test_executor_info_terms_add_up():
    env = ExecutorEnv(load_config("n4m5", **SHORT), k=2)
    env.reset(seed=0)
    env.action_space.seed(1)
    for _ in range(40):
        _, r, _, trunc, info = env.step(env.action_space.sample())
        assert r == pytest.approx(info["reward_h"] + info["reward_v"] + info["reward_cost"], abs=1e-12)
        g = env.geometry
        hx, hy = env.cfg.half_fov
        inside = np.abs(g.yaw[0]) < hx
        expect_h = np.where(inside, 1 - np.abs(g.yaw[0]) / hx, -1).mean()
        assert info["reward_h"] == pytest.approx(expect_h)
    assert trunc


def test_coordinator_reward_hand_computed():
    cfg = load_config("n4m5")
    assert coordinator_reward([0.2, 0.4], [0.5, 0.0], cfg) == pytest.approx(0.3)
    assert coordinator_reward([0.0, 0.0], [0.0, 0.0], cfg) == pytest.approx(-0.1)
    assert coordinator_reward([0.0, 0.0], [0.2, 0.0], cfg) == 0.0


def test_coordinator_period_and_reward_match_an_independent_rollout():
    """The same episode, driven control step by control step in MultiCameraEnv with the same
    scripted executor: its per-step VDM2C gives the coordinator's reward, by eq. 1."""
    from amot_mj.policies import ScriptedExecutor

    cfg = load_config("n4m5", episode_steps=23, coordinator_period=5)
    env = CoordinatorEnv(cfg)
    env.reset(seed=0)
    ref = MultiCameraEnv(cfg)
    ref.reset(seed=0)
    tracker = ScriptedExecutor(cfg)
    rng = np.random.default_rng(0)
    n_steps, trunc = 0, False
    while not trunc:
        g = rng.random(20) < 0.4
        _, r, _, trunc, info = env.step(g.astype(np.int8))
        vd, cov = [], []
        for _ in range(min(5, 23 - ref.sim.t)):
            acts = tracker.act(ref.rp, g.reshape(4, 5))
            _, rew, *_ = ref.step({a: int(x) for a, x in zip(ref.agents, acts, strict=True)})
            vd.append(rew["cam0"])
            cov.append(ref.geometry.metrics["coverage"])
        expect = -0.1 if max(cov) == 0.0 else float(np.mean(vd))
        assert r == pytest.approx(expect, abs=1e-12)
        assert np.array_equal(env.data.qpos, ref.data.qpos)
        n_steps += 1
    assert n_steps == math.ceil(23 / 5) and env.sim.t == 23
