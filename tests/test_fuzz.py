"""Fuzzing with hypothesis: every generated config or action either works or raises a
amot_mj.errors.AmotError (a ValueError or TypeError too) that names what is wrong."""

import dataclasses

import numpy as np
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from amot_mj.config import Config, load_config
from amot_mj.envs import MultiCameraEnv
from amot_mj.errors import AmotError

FIELDS = [f.name for f in dataclasses.fields(Config)]
_ENV = {}


def short_env() -> MultiCameraEnv:
    """One environment for all action examples (built once: hypothesis calls the test often)."""
    if "env" not in _ENV:
        _ENV["env"] = MultiCameraEnv(load_config("n4m5", episode_steps=3))
    env = _ENV["env"]
    env.reset(seed=0)
    return env
values = st.one_of(
    st.none(), st.booleans(), st.integers(-10, 2000), st.floats(allow_nan=True, allow_infinity=True),
    st.floats(0.0, 200.0), st.text(max_size=6), st.sampled_from(["ground", "home", "random",
                                                                 "config", "perimeter", "n4m5"]),
    st.lists(st.floats(-100, 200), max_size=3),
    st.lists(st.lists(st.sampled_from([0.0, 50.0, 100.0, 25.0, -1.0]), min_size=1, max_size=3),
             max_size=7),
    st.tuples(st.integers(-100, 100).map(lambda v: 5.0 * v), st.integers(-100, 100).map(
        lambda v: 5.0 * v)),
)


def plausible(name: str):
    """Values a user might mean for ``name``: inside the field's range or choices (mostly)."""
    if name in Config._RANGES:
        lo, hi = Config._RANGES[name]
        if isinstance(getattr(Config(), name), int):
            return st.integers(int(lo), int(min(hi, lo + 20)))
        return st.floats(lo, min(hi, 4 * getattr(Config(), name) + 1))
    if name in Config._CHOICES:
        return st.sampled_from(Config._CHOICES[name])
    if name == "name":
        return st.text(min_size=1, max_size=8)
    if name == "mounts":
        return st.none()
    grid = st.integers(-36, 36).map(lambda v: 5.0 * v)
    return st.tuples(grid, grid).map(sorted).map(tuple)


field_value = st.sampled_from(FIELDS).flatmap(
    lambda f: st.tuples(st.just(f), st.one_of(plausible(f), plausible(f), values)))
overrides = st.lists(field_value, min_size=1, max_size=3).map(dict)


@settings(max_examples=150, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(overrides)
def test_config_fuzz_works_or_names_the_field(over):
    try:
        cfg = load_config("n4m5", **over)
    except AmotError as err:  # the project's error, never Python's or a library's
        msg = str(err)
        assert any(name in msg for name in over), (over, msg)
        return
    assert cfg.replace() == cfg or cfg.mounts_from_rule
    if cfg.n_cameras * cfg.n_targets <= 64 and cfg.substeps <= 50:
        env = MultiCameraEnv(cfg.replace(episode_steps=2))
        obs, _ = env.reset(seed=0)
        env.step({a: 4 for a in env.agents})
        assert all(np.isfinite(o).all() for o in obs.values())


action_values = st.one_of(st.integers(-3, 12), st.floats(allow_nan=True), st.booleans(), st.none(),
                          st.text(max_size=2), st.integers(0, 8).map(np.int32),
                          st.integers(0, 8).map(lambda v: np.array(v)),
                          st.integers(0, 8).map(float))


@settings(max_examples=200, deadline=None)
@given(st.lists(action_values, min_size=4, max_size=4))
def test_action_fuzz_works_or_names_the_action(acts):
    env = short_env()
    try:
        env.step({f"cam{i}": a for i, a in enumerate(acts)})
    except AmotError as err:  # the project's error, never Python's or a library's
        assert "action" in str(err), str(err)
        assert env.sim.t == 0
        return
    assert env.sim.t == 1


@settings(max_examples=200, deadline=None)
@given(st.one_of(st.lists(st.integers(-3, 12), min_size=0, max_size=6),
                 st.lists(st.floats(allow_nan=True), min_size=4, max_size=4)))
def test_step_array_fuzz(acts):
    env = short_env()
    arr = np.array(acts)
    ok = arr.shape == (4,) and arr.dtype.kind == "i" and ((arr >= 0) & (arr <= 8)).all()
    try:
        env.step_array(arr)
    except AmotError as err:  # the project's error, never Python's or a library's
        assert not ok and "actions" in str(err)
        return
    assert ok and env.sim.t == 1
