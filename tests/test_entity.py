"""The layout-free coordinator: entity features, the pair-attention network (the same output at
any capacity, equivariant to permuting cameras and targets) and CoordinatorEnv over a layout
distribution."""

import numpy as np
import pytest
import torch

from amot_mj.config import load_config
from amot_mj.encoding import ENTITY_FEATURES
from amot_mj.envs.coordinator import CoordinatorEnv
from amot_mj.errors import ConfigError
from amot_mj.policies.entity import ENTITY_DIM, EntityExtractor
from amot_mj.policies.structured import MASKED_LOGIT

LAYOUTS = {"n": [3, 8], "m": [3, 10], "mounts": "random"}


def _random_grid(rng, n, m):
    x = rng.normal(size=(n, m, ENTITY_DIM)).astype(np.float32)
    x[..., -1] = 1.0
    return x


def _pad(x, n_cap, m_cap):
    out = np.zeros((n_cap, m_cap, ENTITY_DIM), np.float32)
    out[:x.shape[0], :x.shape[1]] = x
    return out


def test_entity_dim_matches_the_features():
    assert ENTITY_DIM == len(ENTITY_FEATURES)


def test_the_network_gives_the_same_output_at_any_capacity():
    torch.manual_seed(0)
    rng = np.random.default_rng(0)
    small, big = EntityExtractor(3, 4), EntityExtractor(8, 10)
    big.load_state_dict(small.state_dict())  # one set of weights for every shape
    x = _random_grid(rng, 3, 4)
    with torch.no_grad():
        lo, vo = small(torch.as_tensor(x.reshape(1, -1)))
        lb, vb = big(torch.as_tensor(_pad(x, 8, 10).reshape(1, -1)))
    lb = lb.reshape(8, 10)
    np.testing.assert_allclose(lb[:3, :4].numpy(), lo.reshape(3, 4).numpy(), atol=1e-5)
    assert torch.all(lb[3:] == MASKED_LOGIT) and torch.all(lb[:, 4:] == MASKED_LOGIT)
    np.testing.assert_allclose(vb.numpy(), vo.numpy(), atol=1e-5)


def test_the_network_is_equivariant_to_permuting_cameras_and_targets():
    torch.manual_seed(1)
    net = EntityExtractor(5, 6)
    x = _random_grid(np.random.default_rng(1), 5, 6)
    pc, pt = np.array([3, 0, 4, 1, 2]), np.array([5, 2, 0, 1, 4, 3])
    with torch.no_grad():
        l0, v0 = net(torch.as_tensor(x.reshape(1, -1)))
        l1, v1 = net(torch.as_tensor(x[pc][:, pt].reshape(1, -1)))
    np.testing.assert_allclose(l1.reshape(5, 6).numpy(), l0.reshape(5, 6).numpy()[pc][:, pt],
                               atol=1e-5)
    np.testing.assert_allclose(v1.numpy(), v0.numpy(), atol=1e-5)


def test_an_absent_camera_or_target_is_masked_and_never_nan():
    net = EntityExtractor(4, 5)
    x = _random_grid(np.random.default_rng(2), 4, 5)
    x[1] = 0.0  # camera 1 failed
    x[:, 3] = 0.0  # target 3 left
    with torch.no_grad():
        logits, value = net(torch.as_tensor(x.reshape(1, -1)))
        empty, v_empty = net(torch.zeros(1, 4 * 5 * ENTITY_DIM))  # nothing present at all
    logits = logits.reshape(4, 5)
    assert torch.all(logits[1] == MASKED_LOGIT) and torch.all(logits[:, 3] == MASKED_LOGIT)
    assert torch.isfinite(logits).all() and torch.isfinite(value).all()
    assert torch.all(empty == MASKED_LOGIT) and torch.isfinite(v_empty).all()
    # what an absent pair holds does not reach the present ones
    y = x.copy()
    y[1, :, :-1] = 9.0
    with torch.no_grad():
        other, _ = net(torch.as_tensor(y.reshape(1, -1)))
    assert torch.equal(other.reshape(4, 5), logits)


def test_the_coordinator_env_draws_a_layout_and_gives_its_entity_features():
    cfg = load_config("n4m5", layout=LAYOUTS, episode_steps=12)
    env = CoordinatorEnv(cfg, features="entity")
    n, m = env.sim.n, env.sim.m
    assert (n, m) == (8, 10) and env.observation_space.shape == (n * m * ENTITY_DIM,)
    drawn = set()
    for seed in range(6):
        obs, _ = env.reset(seed=seed)
        x = obs.reshape(n, m, ENTITY_DIM)
        seen = env.seen()
        drawn.add((env.layout.n, env.layout.m))
        assert seen.sum() == env.layout.n * env.layout.m
        np.testing.assert_array_equal(x[..., -1], seen.astype(np.float32))
        assert not x[~seen].any()
        # the unit vectors' angle on a target is the two cameras' triangulation angle
        u, tri = x[..., 3:6], env.geometry.tri
        i, k = np.flatnonzero(env.sim.cams_present)[:2]
        j = np.flatnonzero(env.sim.targets_present)[0]
        assert np.arccos(np.clip(u[i, j] @ u[k, j], -1, 1)) == pytest.approx(tri[i, k, j],
                                                                             abs=1e-3)
        obs2, _, _, _, _ = env.step(np.ones(n * m, dtype=np.int8))  # absent bits are ignored
        assert obs2.shape == obs.shape
    assert len(drawn) > 1


def test_the_coordinator_env_over_layouts_is_deterministic():
    cfg = load_config("n4m5", layout=LAYOUTS, episode_steps=20)

    def run():
        env = CoordinatorEnv(cfg, features="entity")
        out = [env.reset(seed=11)[0]]
        rng = np.random.default_rng(0)
        for _ in range(3):
            out.append(env.step(rng.integers(0, 2, env.action_space.n))[0])
        return np.stack(out)

    np.testing.assert_array_equal(run(), run())


def test_a_layout_distribution_needs_the_entity_features():
    cfg = load_config("n4m5", layout=LAYOUTS)
    with pytest.raises(ConfigError, match="need features='entity'"):
        CoordinatorEnv(cfg)
    with pytest.raises(ConfigError, match="features='pairs' is not"):
        CoordinatorEnv("n4m5", features="pairs")


def test_ppo_trains_the_entity_policy_over_layouts_and_its_weights_run_on_a_preset(tmp_path):
    from stable_baselines3 import PPO
    from stable_baselines3.common.vec_env import DummyVecEnv

    from amot_mj.policies.entity import EntityCoordinatorPolicy
    from amot_mj.policies.io import export_sb3_policy, load_policy

    cfg = load_config("n4m5", layout=LAYOUTS, episode_steps=20)
    vec = DummyVecEnv([lambda: CoordinatorEnv(cfg, features="entity")] * 2)
    kw = {"n_cameras": 8, "n_targets": 10, "hidden": 16, "blocks": 1, "heads": 2}
    model = PPO(EntityCoordinatorPolicy, vec, n_steps=8, batch_size=8, n_epochs=1, seed=0,
                policy_kwargs=kw, device="cpu")
    before = {k: v.clone() for k, v in model.policy.state_dict().items()}
    model.learn(16)
    after = model.policy.state_dict()
    assert any(not torch.equal(before[k], after[k]) for k in before)  # it learned something
    export_sb3_policy(model, tmp_path / "coordinator")
    loaded = load_policy(tmp_path / "coordinator")
    assert isinstance(loaded, EntityCoordinatorPolicy) and loaded.hidden == 16
    for k, v in loaded.state_dict().items():
        assert torch.equal(v, after[k])
    env = CoordinatorEnv("n4m5", features="entity")  # 4 cameras, 5 targets: another capacity
    small = EntityCoordinatorPolicy(env.observation_space, env.action_space, lambda _: 0.0,
                                    **{**kw, "n_cameras": 4, "n_targets": 5})
    small.load_state_dict(loaded.state_dict())  # strict: no weight depends on n or m
    obs, _ = env.reset(seed=0)
    action, _ = small.predict(obs, deterministic=True)
    assert action.shape == (20,) and set(np.unique(action)) <= {0, 1}
    env.step(action)


def test_mean_pooling_round_trips_and_a_bad_pooling_is_refused(tmp_path):
    import json

    from stable_baselines3 import PPO
    from stable_baselines3.common.vec_env import DummyVecEnv

    from amot_mj.policies.entity import EntityCoordinatorPolicy
    from amot_mj.policies.io import PolicyLoadError, export_sb3_policy, load_policy

    vec = DummyVecEnv([lambda: CoordinatorEnv("n4m5", features="entity")])
    kw = {"n_cameras": 4, "n_targets": 5, "hidden": 8, "blocks": 1, "heads": 2, "pooling": "mean"}
    model = PPO(EntityCoordinatorPolicy, vec, n_steps=8, batch_size=8, seed=0, policy_kwargs=kw,
                device="cpu")
    assert model.policy.mlp_extractor.latent_dim_vf == 8  # the mean alone: one hidden width
    obs = torch.zeros(3, 7 * 20)
    assert model.policy.mlp_extractor.forward_critic(obs).shape == (3, 8)
    export_sb3_policy(model, tmp_path / "c")
    loaded = load_policy(tmp_path / "c")
    assert loaded.pooling == "mean"
    for k, v in loaded.state_dict().items():
        assert torch.equal(v, model.policy.state_dict()[k])
    meta = json.loads((tmp_path / "c.json").read_text())
    meta["policy"]["pooling"] = "median"
    (tmp_path / "c.json").write_text(json.dumps(meta))
    with pytest.raises(PolicyLoadError, match="policy.pooling='median' is not meanmax or mean"):
        load_policy(tmp_path / "c")
    with pytest.raises(ValueError, match="pooling='sum' is not one of meanmax, mean"):
        EntityCoordinatorPolicy(vec.observation_space, vec.action_space, lambda _: 0.0,
                                **{**kw, "pooling": "sum"})


def assets_without_generalists(tmp_path, monkeypatch) -> None:
    """Point the package at an assets folder under ``tmp_path`` holding the arena, the shipped
    specialists and their executors, and no generalist."""
    from amot_mj.assets import assets_dir

    real = assets_dir()
    (tmp_path / "policies").mkdir()
    for name in ("arena.xml", "rig.xml"):
        (tmp_path / name).symlink_to(real / name)
    for name in ("hrl", "executors_table1", "SHIPPED.json"):
        (tmp_path / "policies" / name).symlink_to(real / "policies" / name)
    monkeypatch.setenv("AMOT_MJ_ASSETS", str(tmp_path))


@pytest.fixture(scope="module")
def generalist(tmp_path_factory):
    """A tiny generalist coordinator trained over the training layouts (the shipped executors)."""
    from amot_mj.assets import assets_dir
    from amot_mj.train.phases import train_coordinator

    run = tmp_path_factory.mktemp("gen") / "coordinator"
    cfg = load_config("n4m5", layout={**LAYOUTS, "mounts": "perimeter"}, episode_steps=20)
    train_coordinator(cfg, assets_dir() / "policies" / "executors_table1" / "seed0", run, 64, n_envs=2,
                      seed=0, hyper={"policy": "entity", "hidden": 16, "blocks": 1, "heads": 2,
                                     "n_steps": 16, "batch_size": 16},
                      eval_episodes=1, eval_every=32, checkpoint_every=32, progress=False)
    return run


@pytest.mark.parametrize("layout", ["n8m10", "n3m4-random", "n6m6"])
def test_the_generalist_runs_on_any_layout_and_says_so(generalist, layout):
    from amot_mj.envs import MultiCameraEnv
    from amot_mj.evaluate import evaluate
    from amot_mj.policies import make_policy
    from amot_mj.policies.generalist import EntityHierarchical

    cfg = load_config(layout, episode_steps=12)
    env = MultiCameraEnv(cfg)
    policy = make_policy("hrl", env, path=generalist)
    assert isinstance(policy, EntityHierarchical)
    assert "generalist" in repr(policy) and f"n{cfg.n_cameras}m{cfg.n_targets}" in repr(policy)
    a = evaluate(cfg, "hrl", episodes=1, path=generalist, progress=False)
    b = evaluate(cfg, "hrl", episodes=1, path=generalist, progress=False)
    assert a["per_episode"] == b["per_episode"]  # deterministic
    assert a["policy"]["generalist"] and "generalist" in a["policy"]["text"]


def test_the_generalist_never_assigns_a_failed_camera(generalist):
    from amot_mj.envs import MultiCameraEnv
    from amot_mj.policies import make_policy

    cfg = load_config("n6m6", camera_failure_rate=0.2, episode_steps=30)
    env = MultiCameraEnv(cfg)
    policy = make_policy("hrl", env, path=generalist)
    obs, _ = env.reset(seed=3)
    policy.reset(3)
    failed = False
    while env.agents:
        actions = policy.act({a: obs[a] for a in env.agents})  # a failed camera's agent is gone
        gone = ~env.sim.cams_present
        failed |= bool(gone.any())
        assert not policy.assignment()[gone].any()
        obs, _, terms, truncs, _ = env.step(actions)
        if any(truncs.values()):
            break
    assert failed  # the rate makes a failure all but certain in 30 steps


def test_make_policy_takes_the_specialist_where_one_was_trained_and_the_generalist_elsewhere(
        generalist, tmp_path, monkeypatch):
    import shutil

    from amot_mj.envs import MultiCameraEnv
    from amot_mj.policies import make_policy
    from amot_mj.policies.generalist import EntityHierarchical
    from amot_mj.policies.hierarchical import Hierarchical
    from amot_mj.policies.io import PolicyLoadError

    assets_without_generalists(tmp_path, monkeypatch)
    n8m10 = MultiCameraEnv(load_config("n8m10", episode_steps=5))
    with pytest.raises(PolicyLoadError, match="no generalist is shipped"):
        make_policy("hrl", n8m10)
    shutil.copytree(generalist, tmp_path / "policies" / "hrl_generalist" / "g")
    policy = make_policy("hrl", n8m10)
    assert isinstance(policy, EntityHierarchical) and policy.source["kind"] == "shipped"
    assert policy.source["text"].startswith("the generalist (layout-free coordinator) shipped")
    assert isinstance(make_policy("hrl", MultiCameraEnv(load_config("n4m5"))), Hierarchical)
    layouts = MultiCameraEnv(load_config("n4m5", layout=LAYOUTS))
    assert isinstance(make_policy("hrl", layouts), EntityHierarchical)


def test_the_hrl_generalist_method_always_takes_the_generalist(generalist, tmp_path,
                                                                monkeypatch):
    from amot_mj.assets import assets_dir
    from amot_mj.envs import MultiCameraEnv
    from amot_mj.policies import make_policy
    from amot_mj.policies.generalist import EntityHierarchical
    from amot_mj.policies.io import PolicyLoadError

    env = MultiCameraEnv(load_config("n4m5", episode_steps=5))
    specialist = make_policy("hrl", env)
    assert "specialist coordinator for n4m5" in repr(specialist)
    policy = make_policy("hrl_generalist", env, path=generalist)  # on a preset too
    assert isinstance(policy, EntityHierarchical) and "generalist" in repr(policy)
    with pytest.raises(PolicyLoadError, match="holds no layout-free coordinator"):
        make_policy("hrl_generalist", env, path=assets_dir() / "policies" / "hrl" / "n4m5")
    assets_without_generalists(tmp_path, monkeypatch)
    with pytest.raises(PolicyLoadError, match="hrl_generalist: no generalist is shipped"):
        make_policy("hrl_generalist", env)


def test_shipping_a_generalist_keeps_its_executors_inside_the_destination(generalist, tmp_path):
    import json
    import shutil
    import sys
    from pathlib import Path

    from amot_mj.assets import assets_dir
    from amot_mj.envs import MultiCameraEnv
    from amot_mj.errors import UsageError
    from amot_mj.policies.generalist import EntityHierarchical

    sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "scripts"))
    import ship_policies

    dest = tmp_path / "dest"
    with pytest.raises(UsageError, match="are not under --dest"):
        ship_policies.main(["--generalist", str(generalist), "--dest", str(dest)])
    shutil.copytree(assets_dir() / "policies" / "executors_table1" / "seed0",
                    dest / "executors_x" / "seed0")
    run = tmp_path / "run"
    shutil.copytree(generalist, run)
    meta = json.loads((run / "config.json").read_text())
    meta["executors"] = str(dest / "executors_x" / "seed0")
    (run / "config.json").write_text(json.dumps(meta))
    with pytest.raises(UsageError, match="give a plain folder name"):
        ship_policies.main(["--generalist", str(run), "--dest", str(dest), "--name", "../x"])
    ship_policies.main(["--generalist", str(run), "--dest", str(dest), "--name", "g1"])
    shipped = dest / "hrl_generalist" / "g1"
    assert json.loads((shipped / "config.json").read_text())["executors"] == \
        "../../executors_x/seed0"  # relative: the folder moves with the assets
    assert json.loads((dest / "SHIPPED.json").read_text())["generalists"][
        "hrl_generalist/g1"]["run"] == run.as_posix()
    policy = EntityHierarchical.load(MultiCameraEnv(load_config("n3m4", episode_steps=5)),
                                     shipped)
    assert (shipped / "coordinator.pt").read_bytes() == (run / "best" / "policy.pt").read_bytes()
    assert "generalist" in repr(policy)


@pytest.mark.parametrize("over", [{"layout": {"n": [3, 8], "m": [3, 10], "mounts": "random"}},
                                  {"layout": {"n": [3, 8], "m": [3, 10]},
                                   "camera_failure_rate": 0.05}])
def test_the_generalist_passes_the_parallel_api_test_on_random_layouts(generalist, over):
    from pettingzoo.test import parallel_api_test
    from policy_driven import PolicyDriven

    from amot_mj.envs import MultiCameraEnv
    from amot_mj.policies import make_policy

    env = MultiCameraEnv(load_config("n4m5", episode_steps=40, **over))
    driven = PolicyDriven(env, make_policy("hrl_generalist", env, path=generalist))
    parallel_api_test(driven, num_cycles=120)
    assert len(driven.chosen) >= 40  # the policy chose every action of at least one episode


def test_the_scripted_rule_runs_on_a_layout_distribution_and_assigns_only_present_pairs():
    from amot_mj.envs import MultiCameraEnv
    from amot_mj.envs.common import pair_presence
    from amot_mj.evaluate import run_episode
    from amot_mj.policies import make_policy

    cfg = load_config("n4m5", layout={"n": [3, 8], "m": [3, 10]}, camera_failure_rate=0.02,
                      episode_steps=40)
    env = MultiCameraEnv(cfg)
    policy = make_policy("scripted", env)
    sizes = set()
    for seed in range(3):
        obs, _ = env.reset(seed=seed)
        policy.reset(seed=seed)
        sizes.add((env.layout.n, env.layout.m))
        while env.agents:
            acts = policy.act({a: obs[a] for a in env.agents})
            assert set(acts) == set(env.agents)
            assert not (policy.assignment() & ~pair_presence(env.sim)).any()
            assert not (policy.assigner.assignment() & ~pair_presence(env.sim)).any()
            obs, *_ = env.step(acts)
    assert len(sizes) > 1
    scripted = [run_episode(env, policy, s)["vdm2c"] for s in range(3)]
    fixed = [run_episode(env, make_policy("fixed", env), s)["vdm2c"] for s in range(3)]
    assert scripted == [run_episode(env, policy, s)["vdm2c"] for s in range(3)]
    assert np.mean(scripted) > np.mean(fixed)
