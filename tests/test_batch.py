"""The batched stepping paths (World.join, ExecutorVecEnv, VecMultiCamera) compute exactly what
the copies compute one by one: same seed, same trajectory, bit for bit."""

from __future__ import annotations

import gymnasium as gym
import numpy as np
import pytest
from stable_baselines3.common.vec_env import DummyVecEnv

from amot_mj import seeds
from amot_mj.config import load_config
from amot_mj.envs import CoordinatorEnv, ExecutorEnv, MultiCameraEnv
from amot_mj.train.sb3_envs import CoordinatorVecEnv, ExecutorVecEnv


@pytest.fixture
def executors():
    from amot_mj.assets import assets_dir

    return assets_dir() / "policies" / "executors"  # the K = 3 bank the tests ship


def assert_same(x, y, where=""):
    if isinstance(x, dict):
        assert list(x) == list(y), where
        for k in x:
            assert_same(x[k], y[k], f"{where}.{k}")
    elif isinstance(x, (list, tuple)):
        assert len(x) == len(y), where
        for i, (a, b) in enumerate(zip(x, y, strict=True)):
            assert_same(a, b, f"{where}[{i}]")
    elif isinstance(x, np.ndarray):
        assert x.dtype == y.dtype and x.shape == y.shape and np.array_equal(x, y), where
    else:
        assert type(x) is type(y) and x == y, (where, x, y)


def geometry_of(env):
    g = env.geometry
    return [g.yaw, g.pitch, g.dist, g.covered, g.tri, g.metrics]


@pytest.mark.parametrize("preset, k, extra", [
    ("n4m5", 2, {"executor_targets": "mixed", "executor_mounts": "config"}),
    ("n6m6-occ", 3, {"executor_cover_bonus": 0.5, "executor_init": "home"}),
])
def test_executor_vec_env_steps_exactly_like_dummy_vec_env(preset, k, extra):
    cfg = load_config(preset, episode_steps=25, **extra)
    fns = [lambda: ExecutorEnv(cfg, k) for _ in range(4)]
    a, b = DummyVecEnv(fns), ExecutorVecEnv(fns)
    a.seed(11)
    b.seed(11)
    assert_same(a.reset(), b.reset())
    acts = np.random.default_rng(0).integers(0, 9, size=(60, 4))  # two episode ends
    for t, act in enumerate(acts):
        ra, rb = a.step(act), b.step(act)
        assert_same(list(ra), list(rb), f"step {t}")
        for ea, eb in zip(a.envs, b.envs, strict=True):
            assert_same(geometry_of(ea), geometry_of(eb), f"geometry at step {t}")
            assert ea.sim.t == eb.sim.t and np.array_equal(ea.sim.waypoints, eb.sim.waypoints)
    assert all(e.sim.t == 10 for e in b.envs)  # reset at steps 25 and 50


def test_executor_vec_env_refuses_what_it_cannot_batch():
    cfg = load_config("n4m5")
    with pytest.raises(TypeError, match="bare ExecutorEnv"):
        ExecutorVecEnv([lambda: gym.wrappers.TimeLimit(ExecutorEnv(cfg, 2), 10)])
    with pytest.raises(ValueError, match="one config and k"):
        ExecutorVecEnv([lambda: ExecutorEnv(cfg, 2), lambda: ExecutorEnv(cfg, 3)])
    vec = ExecutorVecEnv([lambda: ExecutorEnv(cfg, 2)] * 2)
    vec.reset()
    with pytest.raises(TypeError, match="integer"):
        vec.step(np.array([np.nan, 1.0]))
    with pytest.raises(ValueError, match="outside 0..8"):
        vec.step(np.array([3, 9]))


def test_batched_executor_training_gives_the_same_weights(tmp_path):
    import torch

    from amot_mj.train.phases import train_executor

    cfg = load_config("n4m5", episode_steps=30)
    weights = []
    for batch in (False, True):
        run_dir = tmp_path / f"b{int(batch)}"
        train_executor(cfg, 2, run_dir, 384, n_envs=3, seed=1, batch=batch, progress=False,
                       eval_episodes=1, eval_every=10**6, checkpoint_every=10**6,
                       hyper={"net_arch": [16], "n_steps": 64, "batch_size": 64})
        weights.append(torch.load(run_dir / "final" / "policy.pt", weights_only=True))
    a, b = weights
    assert all(torch.equal(a[k], b[k]) for k in a)


@pytest.mark.parametrize("preset", ["n4m5", "n6m6-occ"])
def test_vec_multi_camera_steps_exactly_like_the_copies_alone(preset):
    from amot_mj.marl.team_envs import VecMultiCamera

    cfg = load_config(preset, episode_steps=9)
    vec = VecMultiCamera(cfg, 3, seed=4)
    alone = [MultiCameraEnv(cfg) for _ in range(3)]
    episode = 0
    for e in alone:
        e.reset(seed=seeds.training_seed("mappo", 4, episode))
        episode += 1
    obs, info = vec.reset()
    acts = np.random.default_rng(2).integers(0, 9, size=(20, 3, cfg.n_cameras))
    for t, act in enumerate(acts):
        obs, rew, term, trunc, info = vec.step(act)
        rewards, dones = rew[:, 0], trunc[:, 0]
        assert (rew == rewards[:, None]).all() and not term.any()  # one team reward, no deaths
        assert (trunc == dones[:, None]).all()
        for i, e in enumerate(alone):
            e.step_array(act[i])
            assert rewards[i] == e.geometry.metrics["vdm2c"], t
            assert dones[i] == (e.sim.t >= cfg.episode_steps) == e.sim.episode_over
            if dones[i]:
                e.reset(seed=seeds.training_seed("mappo", 4, episode))
                episode += 1
            assert np.array_equal(obs[i], e.rp.reshape(cfg.n_cameras, -1)), t
            assert_same(geometry_of(vec.envs[i]), geometry_of(e), f"step {t}")
    assert vec.episodes == episode == 9


def test_vec_multi_camera_names_bad_actions():
    from amot_mj.marl.team_envs import VecMultiCamera

    vec = VecMultiCamera(load_config("n4m5", episode_steps=3), 2, seed=0)
    vec.reset()
    with pytest.raises(ValueError, match="shape"):
        vec.step(np.zeros((2, 3), dtype=np.int64))
    with pytest.raises(TypeError, match="integers"):
        vec.step(np.full((2, 4), np.nan))
    for _ in range(3):
        vec.step(np.zeros((2, 4), dtype=np.int64))  # auto-resets at the end: no error
    vec.envs[0].sim.t = 3
    with pytest.raises(RuntimeError, match="reset"):
        vec.step(np.zeros((2, 4), dtype=np.int64))


def test_an_unstable_copy_raises_naming_the_settings():
    from amot_mj.errors import PhysicsError
    from amot_mj.marl.team_envs import VecMultiCamera

    vec = VecMultiCamera(load_config("n4m5"), 3, seed=0)
    vec.reset()
    model = vec.envs[1].model  # one copy's servo made far too stiff: it diverges
    model.actuator_gainprm[:, 0] = 1e7
    model.actuator_biasprm[:, 1] = -1e7
    with pytest.raises(PhysicsError, match="timestep=0.005.*servo_kp"):
        for _ in range(20):
            vec.step(np.full((3, 4), 8, dtype=np.int64))


def test_training_leaves_torch_distribution_checks_as_they_were():
    import torch

    from amot_mj.train.sb3 import unchecked_distributions

    assert torch.distributions.Distribution._validate_args is True
    with unchecked_distributions():
        assert torch.distributions.Distribution._validate_args is False
    assert torch.distributions.Distribution._validate_args is True
    with pytest.raises(KeyError), unchecked_distributions():
        raise KeyError("a failing run")
    assert torch.distributions.Distribution._validate_args is True


@pytest.mark.parametrize("preset, executor", [("n4m5", "scripted"), ("n6m6-occ", "bank")])
def test_coordinator_vec_env_steps_exactly_like_dummy_vec_env(preset, executor, executors):
    from amot_mj.policies.hierarchical import ExecutorBank

    # 23 control steps: 4 full periods and a short one, then the resets
    cfg = load_config(preset, episode_steps=23)
    bank = ExecutorBank.load(executors, cfg) if executor == "bank" else None
    fns = [lambda: CoordinatorEnv(cfg, bank)] * 3
    a, b = DummyVecEnv(fns), CoordinatorVecEnv(fns)
    a.seed(5)
    b.seed(5)
    assert_same(a.reset(), b.reset())
    acts = np.random.default_rng(1).integers(0, 2, size=(14, 3, cfg.n_cameras * cfg.n_targets))
    for t, act in enumerate(acts.astype(np.int8)):
        assert_same(list(a.step(act)), list(b.step(act)), f"decision {t}")
        for ea, eb in zip(a.envs, b.envs, strict=True):
            assert_same(geometry_of(ea), geometry_of(eb), f"geometry at decision {t}")
    # episodes of 5 decisions (4 periods of 5 steps, one of 3): reset after decisions 5 and 10,
    # then 4 full periods
    assert b.envs[0].sim.t == 20


def test_coordinator_vec_env_falls_back_for_copies_out_of_step():

    cfg = load_config("n4m5", episode_steps=20)
    fns = [lambda: CoordinatorEnv(cfg)] * 2
    a, b = DummyVecEnv(fns), CoordinatorVecEnv(fns)
    for v in (a, b):
        v.seed(2)
        v.reset()
        v.step(np.ones((2, 20), dtype=np.int8))
        v.env_method("reset", seed=9, indices=[1])  # copy 1 starts over by hand
    act = np.zeros((2, 20), dtype=np.int8)
    for _ in range(5):
        assert_same(list(a.step(act)), list(b.step(act)))
    with pytest.raises(TypeError, match="bare CoordinatorEnv"):
        CoordinatorVecEnv([lambda: gym.wrappers.TimeLimit(CoordinatorEnv(cfg), 10)])


def test_batched_coordinator_training_gives_the_same_weights(executors, tmp_path):
    import torch

    from amot_mj.train.phases import train_coordinator

    cfg = load_config("n4m5", episode_steps=30)
    weights = []
    for batch in (False, True):
        run_dir = tmp_path / f"b{int(batch)}"
        train_coordinator(cfg, executors, run_dir, 96, n_envs=3, seed=1, batch=batch,
                          progress=False, eval_episodes=1, eval_every=10**6,
                          checkpoint_every=10**6,
                          hyper={"n_steps": 16, "batch_size": 24, "hidden": 16})
        weights.append(torch.load(run_dir / "final" / "policy.pt", weights_only=True))
    a, b = weights
    flat = a.get("policy", a)
    assert all(torch.equal(flat[k], b.get("policy", b)[k]) for k in flat)
