"""Every method evaluates with a camera that fails mid-episode (n6m6, `camera_failures: 1`): the
specialists keep acting for the team they were trained for (a failed camera's features are zeros
and its actions are ignored), and the evaluation counts the step metrics of the cameras left."""

import numpy as np
import pytest

from amot_mj.config import load_config
from amot_mj.evaluate import evaluate
from amot_mj.policies import METHODS


@pytest.mark.parametrize("method", METHODS)
def test_every_method_runs_while_a_camera_fails(method):
    cfg = load_config("n6m6", camera_failures=1, episode_steps=25)
    res = evaluate(cfg, method, episodes=2, progress=False)
    assert np.isfinite(res["vdm2c"]["mean"]) and 0.0 <= res["vdm2c"]["mean"] <= 100.0
    again = evaluate(cfg, method, episodes=2, progress=False)
    assert again["per_episode"] == res["per_episode"]  # same seeds, same failures, same numbers


def test_failures_lower_the_fixed_cameras_score():
    base = evaluate(load_config("n6m6", episode_steps=60), "fixed", episodes=3, progress=False)
    fail = evaluate(load_config("n6m6", episode_steps=60, camera_failures=5), "fixed", episodes=3,
                    progress=False)
    assert fail["vdm2c"]["mean"] < base["vdm2c"]["mean"] - 10
