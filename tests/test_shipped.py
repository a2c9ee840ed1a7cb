"""The policies shipped under assets/policies load for every preset and act deterministically."""

import numpy as np
import pytest

from amot_mj.config import PRESETS, load_config
from amot_mj.envs import MultiCameraEnv
from amot_mj.evaluate import run_episode
from amot_mj.policies import make_policy
from amot_mj.policies.io import PolicyLoadError


@pytest.mark.parametrize("method", ["hrl", "mappo", "maddpg"])
@pytest.mark.parametrize("preset", PRESETS)
def test_shipped_policy_loads_and_acts(method, preset):
    env = MultiCameraEnv(load_config(preset, episode_steps=15))
    policy = make_policy(method, env)  # no path: the shipped policy for this preset
    a = run_episode(env, policy, seed=5)
    b = run_episode(env, make_policy(method, env), seed=5)
    assert a == b and 0.0 <= a["vdm2c"] <= 1.0
    if method == "hrl":
        assert policy.assignment().shape == (env.sim.n, env.sim.m)


def test_shipped_policy_for_other_preset_is_refused():
    from amot_mj.assets import assets_dir

    env = MultiCameraEnv(load_config("n6m6"))
    with pytest.raises(PolicyLoadError, match="n_cameras"):
        make_policy("hrl", env, path=assets_dir() / "policies" / "hrl" / "n4m5")
    with pytest.raises(PolicyLoadError, match="n_targets"):
        make_policy("mappo", env, path=assets_dir() / "policies" / "mappo" / "n6m5")


def test_unshipped_preset_says_how_to_train():
    env = MultiCameraEnv(load_config("n4m5", name="custom"))
    with pytest.raises(FileNotFoundError, match="train"):
        make_policy("mappo", env)
    assert np.isfinite(env.reset(seed=0)[0]["cam0"]).all()
