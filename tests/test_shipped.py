"""The policies shipped under assets/policies load for every preset, act deterministically, reach
a stated floor that random actions fail, and beat their own copies with random weights."""

import numpy as np
import pytest
import torch

from amot_mj.config import TABLE1_PRESETS, load_config
from amot_mj.envs import MultiCameraEnv
from amot_mj.evaluate import run_episode
from amot_mj.policies import make_policy
from amot_mj.policies.base import Policy
from amot_mj.policies.io import PolicyLoadError
from amot_mj.seeds import VAL_SEED_START

# Mean VDM2C (x100) over 3 validation episodes of 100 steps that each shipped policy must reach.
# Measured (2026-12-20, same episodes; `python tests/test_shipped.py` prints every figure):
# random actions 37.7-57.1, fixed cameras 72.4-85.2, the shipped policies 73.6 (n4m5
# MADDPG) to 93.0 (n6m5 hierarchy), their copies with random weights (scramble seed 0) 4.9-37.7,
# except the n6m6 hierarchy's at 83.2: its random coordinator assigns no camera a target, so every
# camera holds still and scores what fixed cameras score. No floor separates that from a trained
# policy without failing MADDPG, which scores below fixed cameras on four presets over these
# short episodes, so each shipped policy must also beat its own random-weight copy by
# SCRAMBLED_MARGIN (measured smallest gap: 7.0, that n6m6 hierarchy; every other gap is over 55).
FLOORS = {"n4m5": 60.0, "n4m6": 55.0, "n4m7": 55.0, "n6m5": 70.0, "n6m6": 70.0}
FLOOR_SEEDS = [VAL_SEED_START, VAL_SEED_START + 1, VAL_SEED_START + 2]
SCRAMBLED_MARGIN = 5.0
SHIPPED_METHODS = ("hrl", "mappo", "mappo_bc", "maddpg")


class RandomActions(Policy):
    def __init__(self, env, seed=0):
        super().__init__(env)
        self.rng = np.random.default_rng(seed)

    def act_array(self, observations):
        return self.rng.integers(0, 9, len(self.agents))


def scramble(policy, seed: int):
    """The same policy with random weights (what the floor must rule out)."""
    mods = ([policy.impl.actor if hasattr(policy.impl, "actor") else policy.impl.actors]
            if hasattr(policy, "impl") else
            [policy.coordinator, *policy.executors.models.values()])
    g = torch.Generator().manual_seed(seed)
    with torch.no_grad():
        for mod in mods:
            for prm in mod.parameters():
                prm.copy_(torch.randn(prm.shape, generator=g) * 0.5)
    return policy


def score(env, make) -> float:
    return 100 * float(np.mean([run_episode(env, make(), s)["vdm2c"] for s in FLOOR_SEEDS]))


def figures(preset: str) -> dict:
    """Score (see `score`) of random actions, fixed cameras, and each shipped policy beside its
    random-weight copy (key ``method~0``) on ``preset``."""
    env = MultiCameraEnv(load_config(preset, episode_steps=100))
    row = {"random": score(env, lambda: RandomActions(env)),
           "fixed": score(env, lambda: make_policy("fixed", env))}
    for method in SHIPPED_METHODS:
        row[method] = score(env, lambda m=method: make_policy(m, env))
        row[method + "~0"] = score(env, lambda m=method: scramble(make_policy(m, env), 0))
    return row


@pytest.mark.parametrize("preset", TABLE1_PRESETS)
def test_shipped_policies_beat_the_floor_random_fails(preset):
    row, floor = figures(preset), FLOORS[preset]
    assert row["random"] < floor
    for method in SHIPPED_METHODS:
        assert row[method] >= floor, method
        assert row[method] >= row[method + "~0"] + SCRAMBLED_MARGIN, (method, row)


@pytest.mark.parametrize("method", SHIPPED_METHODS)
@pytest.mark.parametrize("preset", TABLE1_PRESETS)
def test_shipped_policy_loads_and_acts(method, preset):
    env = MultiCameraEnv(load_config(preset, episode_steps=15))
    policy = make_policy(method, env)  # no path: the shipped policy for this preset
    a = run_episode(env, policy, seed=5)
    b = run_episode(env, make_policy(method, env), seed=5)
    assert a == b
    if method == "hrl":
        assert policy.assignment().shape == (env.sim.n, env.sim.m)


def test_shipped_policy_for_other_preset_is_refused():
    from amot_mj.assets import assets_dir

    env = MultiCameraEnv(load_config("n6m6"))
    with pytest.raises(PolicyLoadError, match="n_cameras"):
        make_policy("hrl", env, path=assets_dir() / "policies" / "hrl" / "n4m5")
    with pytest.raises(PolicyLoadError, match="n_targets"):
        make_policy("mappo", env, path=assets_dir() / "policies" / "mappo" / "n6m5")


def test_unshipped_settings_say_how_to_train():
    from amot_mj.policies.io import PolicyLoadError

    env = MultiCameraEnv(load_config("n4m5", name="custom", n_cameras=5))
    with pytest.raises(PolicyLoadError, match="n_cameras.*train one with"):
        make_policy("maddpg", env)
    # MAPPO takes its shipped generalist where no specialist was trained for the settings
    assert make_policy("mappo", env).source["generalist"] is True
    assert np.isfinite(env.reset(seed=0)[0]["cam0"]).all()
    # a config of another name with a shipped policy's settings takes that policy
    assert make_policy("mappo", MultiCameraEnv(load_config("n4m5", name="custom"))).name == "mappo"


@pytest.mark.parametrize("key,algo", [("mappo_generalist", "mappo"),
                                       ("mappo_bc_generalist", "mappo_bc")])
def test_the_mappo_generalist_keys_take_the_generalist_even_on_a_preset(key, algo):
    """``mappo_generalist`` and ``mappo_bc_generalist`` take the shipped generalist where
    ``mappo`` (``mappo_bc``) takes the specialist, and refuse a specialist's folder."""
    from amot_mj.assets import assets_dir
    from amot_mj.policies.io import PolicyLoadError

    env = MultiCameraEnv(load_config("n4m5", episode_steps=6))
    specialist, generalist = make_policy(algo, env), make_policy(key, env)
    assert not specialist.source.get("generalist")
    assert generalist.source["generalist"] is True and generalist.name == algo
    assert "generalist" in repr(generalist) or "generalist" in generalist.source["text"]
    obs, _ = env.reset(seed=3)
    generalist.reset(3)
    a = generalist.act(obs)
    assert set(a) == set(env.agents)
    with pytest.raises(PolicyLoadError, match=f"{key}: .*specialist.*use method {algo}"):
        make_policy(key, env, path=assets_dir() / "policies" / algo / "n4m5")


def test_the_shipped_record_is_each_sweeps_own_choice():
    """SHIPPED.json names, for every shipped (method, preset), the sweep and the training seed
    it came from: the seed its sweep's report chose (``results/<sweep>/shipped_seeds.json``),
    from the sweep file of that name, and one sweep per (method, preset)."""
    import json
    from pathlib import Path

    import yaml

    root = Path(__file__).resolve().parents[1]
    record = json.loads((root / "assets" / "policies" / "SHIPPED.json").read_text())["sweeps"]
    assert record, "SHIPPED.json names no sweep"
    owners = {}
    for name, rec in record.items():
        assert rec["sweep"] == name
        assert yaml.safe_load((root / rec["sweep_file"]).read_text())["name"] == name
        chosen = json.loads((root / "results" / name / "shipped_seeds.json").read_text())
        assert rec["seeds"] and all(chosen[k] == s for k, s in rec["seeds"].items()), name
        for key in rec["seeds"]:
            assert owners.setdefault(key, name) == name, f"{key} shipped by two sweeps"
        for key in rec["seeds"]:  # the files are there
            method, preset = key.split("/")
            folder = root / "assets" / "policies" / method / preset
            assert folder.is_dir() and any(folder.iterdir()), f"{key}: nothing in {folder}"


def measure() -> None:
    """Print the figures behind FLOORS and SCRAMBLED_MARGIN, preset by preset."""
    for preset in TABLE1_PRESETS:
        print(preset, " ".join(f"{k} {v:.1f}" for k, v in figures(preset).items()), flush=True)


if __name__ == "__main__":
    measure()


@pytest.mark.parametrize("key", ["hrl_generalist", "mappo_generalist", "mappo_bc_generalist"])
def test_every_shipped_generalist_passes_the_parallel_api_test_on_random_layouts(key):
    """Each generalist's shipped weights drive the env through PettingZoo's checker on a new
    random layout at every reset (n 3-8, m 3-10, random mounts), cameras failing too."""
    from pettingzoo.test import parallel_api_test
    from policy_driven import PolicyDriven

    env = MultiCameraEnv(load_config("n4m5", episode_steps=40, camera_failure_rate=0.02,
                                     layout={"n": [3, 8], "m": [3, 10], "mounts": "random"}))
    driven = PolicyDriven(env, make_policy(key, env))
    parallel_api_test(driven, num_cycles=120)
    assert len(driven.chosen) >= 40
