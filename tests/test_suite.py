"""The suite test: every environment x every preset, the way dm_control tests its suite.

Environments: `ExecutorEnv` for k = 1..7, `CoordinatorEnv` (the scripted executor, and the
shipped executor bank), `MultiCameraEnv`, and `amot_mj.envs.warp.BatchedMultiCameraEnv` on the CPU
(where MuJoCo Warp is installed). Presets: the paper's five and the two occluder worlds.
Properties, each for every pair:

- the official checkers: Gymnasium's and SB3's ``check_env``, PettingZoo's ``parallel_api_test``
  and ``parallel_seed_test``;
- observations finite and inside the observation space, rewards inside their documented range;
- the same seed gives the same trajectory, bit for bit;
- what an env returns is never changed by later steps, and writing into it never changes the
  env (returned arrays share no memory with its state, or are read-only);
- reset randomises (another seed, or no seed, gives another start).

`MultiCameraEnv` also runs with a layout distribution (a new number of cameras and targets and
new mounts at every reset), and with events: cameras that fail (terminated agents) and targets
that leave and enter during an episode. Episodes are short (config overrides), so the whole suite runs in a
minute or two.
"""

from __future__ import annotations

import copy
import dataclasses
import math
import warnings

import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env as gym_check_env
from pettingzoo.test import parallel_api_test, parallel_seed_test
from stable_baselines3.common.env_checker import check_env as sb3_check_env

from amot_mj.config import ALL_PRESETS, OCCLUDER_PRESETS, load_config
from amot_mj.envs import CoordinatorEnv, ExecutorEnv, MultiCameraEnv

KS = range(1, 8)  # ExecutorEnv's k: 1 .. the largest m of the presets
STEPS = 7  # control steps per episode in the suite
SHORT = {"episode_steps": STEPS, "coordinator_period": 3}  # coordinator: periods 3, 3, 1
ROLLOUT = 2 * STEPS + 2  # steps of a rollout: it crosses two episode ends


def cfg_of(preset: str, **over):
    return load_config(preset, **{**SHORT, **over})


def bank(cfg):
    from amot_mj.assets import assets_dir
    from amot_mj.policies.hierarchical import ExecutorBank

    return ExecutorBank.load(assets_dir() / "policies" / "executors", cfg)


# ---- the environments, by name -------------------------------------------------------------

def make_gym(kind: str, preset: str, **over):
    cfg = cfg_of(preset, **over)
    if kind.startswith("executor-k"):
        return ExecutorEnv(cfg, k=int(kind[len("executor-k"):]))
    if kind == "coordinator":
        return CoordinatorEnv(cfg)
    if kind == "coordinator-bank":
        return CoordinatorEnv(cfg, executor=bank(cfg))
    raise ValueError(kind)


GYM = [f"executor-k{k}" for k in KS] + ["coordinator"]
GYM_CASES = [pytest.param(kind, p, id=f"{kind}-{p}") for kind in GYM for p in ALL_PRESETS]
BANK_CASES = [pytest.param("coordinator-bank", p, id=f"coordinator-bank-{p}",
                           marks=pytest.mark.slow) for p in ALL_PRESETS]


def reward_range(env) -> tuple[float, float]:
    """The documented range of a step's reward."""
    cfg = env.cfg
    if isinstance(env, ExecutorEnv):  # reward_h, reward_v in [-1, 1], -beta * (0..2), cover
        return -2.0 - 2.0 * cfg.beta, 2.0 + cfg.executor_cover_bonus
    if isinstance(env, CoordinatorEnv):  # a mean VDM2C, or no_cover_reward
        return min(0.0, cfg.no_cover_reward), 1.0
    return 0.0, 1.0  # MultiCameraEnv: VDM2C


# ---- comparing and copying what an env returns ----------------------------------------------

def same(a, b, where="") -> None:
    """Exact equality of nested returns (dicts, tuples, arrays, scalars)."""
    if isinstance(a, dict):
        assert isinstance(b, dict) and a.keys() == b.keys(), where
        for k in a:
            same(a[k], b[k], f"{where}/{k}")
    elif isinstance(a, (list, tuple)):
        assert type(a) is type(b) and len(a) == len(b), where
        for i, (x, y) in enumerate(zip(a, b, strict=True)):
            same(x, y, f"{where}[{i}]")
    elif isinstance(a, np.ndarray):
        assert isinstance(b, np.ndarray) and a.dtype == b.dtype and a.shape == b.shape, where
        assert np.array_equal(a, b), where
    else:
        assert type(a) is type(b) and a == b, (where, a, b)


def arrays_in(x):
    """Every ndarray inside a nested return."""
    if isinstance(x, np.ndarray):
        yield x
    elif isinstance(x, dict):
        for v in x.values():
            yield from arrays_in(v)
    elif isinstance(x, (list, tuple)):
        for v in x:
            yield from arrays_in(v)


def numbers_in(x):
    """Every number of a nested return, as float64 arrays (bools excluded)."""
    for a in arrays_in(x):
        if a.dtype.kind in "fiu":
            yield a.astype(np.float64)
    if isinstance(x, dict):
        for v in x.values():
            if isinstance(v, (float, int)) and not isinstance(v, bool):
                yield np.float64(v)
            elif isinstance(v, dict):
                yield from numbers_in(v)


def internal_arrays(env) -> list[np.ndarray]:
    """The arrays an env holds: its own attributes, its Simulation's, MuJoCo's buffers and the
    fields of its latest sensing."""
    sim = env.sim
    out = []
    for obj in (env, sim, getattr(env, "geometry", None)):
        if obj is None:
            continue
        fields = (vars(obj).values() if not dataclasses.is_dataclass(obj)
                  else [getattr(obj, f.name) for f in dataclasses.fields(obj)])
        out += [v for v in fields if isinstance(v, np.ndarray)]
    out += [getattr(sim.data, k) for k in ("qpos", "qvel", "act", "ctrl", "mocap_pos",
                                           "xpos", "xmat", "cam_xpos", "cam_xmat", "geom_xpos")]
    out += [sim.model.body_pos, sim.model.body_quat]
    return out


def scribble(x) -> None:
    """Overwrite every writable array of a nested return."""
    for a in arrays_in(x):
        if a.flags.writeable:
            a[...] = 1 if a.dtype == bool else 7


# ---- rollouts --------------------------------------------------------------------------------

def gym_rollout(env, seed: int, steps: int = ROLLOUT, on_return=None) -> list:
    """reset(seed), then seeded random actions for ``steps`` steps, resetting (without a seed)
    where an episode ends. Returns the copies of everything the env returned."""
    env.action_space.seed(seed)
    out = env.reset(seed=seed)
    trace = [copy.deepcopy(out)]
    if on_return:
        on_return(env, out)
    for _ in range(steps):
        out = env.step(env.action_space.sample())
        trace.append(copy.deepcopy(out))
        if on_return:
            on_return(env, out)
        if out[2] or out[3]:
            out = env.reset()
            trace.append(copy.deepcopy(out))
            if on_return:
                on_return(env, out)
    return trace


def parallel_rollout(env, seed: int, steps: int = ROLLOUT, on_return=None) -> list:
    rng = np.random.default_rng(seed)
    out = env.reset(seed=seed)
    trace = [copy.deepcopy(out)]
    if on_return:
        on_return(env, out)
    for _ in range(steps):
        if not env.agents:
            out = env.reset()
        else:
            out = env.step({a: int(rng.integers(9)) for a in env.agents})
        trace.append(copy.deepcopy(out))
        if on_return:
            on_return(env, out)
    return trace


def check_values(env, trace) -> None:
    """Finite observations inside the space, rewards inside the documented range, finite infos."""
    lo, hi = reward_range(env)
    multi = isinstance(env, MultiCameraEnv)
    for out in trace:
        obs = out[0]
        for agent, o in (obs.items() if multi else [(None, obs)]):
            space = env.observation_space(agent) if multi else env.observation_space
            assert np.isfinite(o).all() and space.contains(o), (agent, o)
        if len(out) == 5:
            rewards = out[1].values() if multi else [out[1]]
            for r in rewards:
                assert isinstance(r, float) and math.isfinite(r) and lo <= r <= hi, r
        for x in numbers_in(out[-1]):
            assert np.isfinite(x).all()
    if isinstance(env, ExecutorEnv):  # the reward is the sum of its terms
        for out in trace:
            if len(out) == 5:
                info = out[4]
                terms = sum(v for k, v in info.items() if k.startswith("reward_"))
                assert out[1] == pytest.approx(terms, abs=1e-12)


def no_shared_state(env, out) -> None:
    """What the env just returned shares no memory with its state, unless it is read-only."""
    inner = internal_arrays(env)
    for a in arrays_in(out):
        if a.flags.writeable:
            hit = [b.shape for b in inner if np.shares_memory(a, b)]
            assert not hit, f"a returned {a.shape} array shares memory with internal {hit}"
        else:
            with pytest.raises(ValueError):
                a[...] = a  # read-only: writing raises instead of reaching the env


def returns_stay_and_scribbles_do_nothing(rollout, make, seed: int) -> None:
    """Returned values never change under later steps; overwriting them changes nothing."""
    kept = []
    clean = rollout(make(), seed, on_return=lambda env, out: kept.append(out))
    same(clean, [copy.deepcopy(x) for x in kept], "a return changed after later steps")

    def hostile(env, out):
        no_shared_state(env, out)
        scribble(out)

    same(clean, rollout(make(), seed, on_return=hostile), "writing into a return")


def first_obs(out):
    obs = out[0]
    return np.concatenate([obs[a] for a in sorted(obs)]) if isinstance(obs, dict) else obs


def check_reset_randomises(env) -> None:
    a = first_obs(env.reset(seed=1))
    b = first_obs(env.reset(seed=2))
    c = first_obs(env.reset())  # no seed: the stream goes on
    d = first_obs(env.reset(seed=1))
    assert not np.array_equal(a, b) and not np.array_equal(b, c) and not np.array_equal(a, c)
    assert np.array_equal(a, d)


# ---- Gymnasium environments ------------------------------------------------------------------

@pytest.mark.parametrize(("kind", "preset"), GYM_CASES + BANK_CASES)
def test_gym_env(kind, preset):
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # SB3's advice (e.g. on unnormalised boxes), not errors
        gym_check_env(make_gym(kind, preset), skip_render_check=True)
        sb3_check_env(make_gym(kind, preset), warn=True)
    env = make_gym(kind, preset)
    trace = gym_rollout(env, seed=3)
    check_values(env, trace)
    same(trace, gym_rollout(make_gym(kind, preset), seed=3), "same seed, same trajectory")
    assert not _equal(trace, gym_rollout(make_gym(kind, preset), seed=4))
    returns_stay_and_scribbles_do_nothing(gym_rollout, lambda: make_gym(kind, preset), 5)
    check_reset_randomises(env)


def _equal(a, b) -> bool:
    try:
        same(a, b)
    except AssertionError:
        return False
    return True


# ---- MultiCameraEnv --------------------------------------------------------------------------

# layouts as data: a new layout at every reset (amot_mj.layouts)
LAYOUTS = {
    "n4m5 random layouts": ("n4m5", {"layout": {"n": [3, 8], "m": [3, 10], "mounts": "random"}}),
    "n6m6-occ perimeter layouts": ("n6m6-occ", {"layout": {"n": [2, 6], "m": [1, 7]}}),
    # cameras that fail (terminated agents) and targets that leave and enter mid-episode
    "n4m5 layouts and events": ("n4m5", {"layout": {"n": [3, 8], "m": [3, 10]},
                                         "camera_failure_rate": 0.1, "target_leave_rate": 0.1,
                                         "target_enter_rate": 0.2}),
    "n6m6 events": ("n6m6", {"camera_failure_rate": 0.1, "target_leave_rate": 0.2}),
}


@pytest.mark.parametrize("preset", list(ALL_PRESETS) + list(LAYOUTS))
def test_multi_camera_env(preset):
    preset, over = LAYOUTS.get(preset, (preset, {}))
    cfg = cfg_of(preset, **over)
    parallel_api_test(MultiCameraEnv(cfg), num_cycles=ROLLOUT)
    parallel_seed_test(lambda: MultiCameraEnv(cfg), num_cycles=ROLLOUT)
    env = MultiCameraEnv(cfg)
    trace = parallel_rollout(env, seed=3)
    check_values(env, trace)
    for out in trace:  # every agent the same info, with the reconstruction's mask beside it
        infos = out[-1]
        for info in infos.values():
            same(info, infos[env.possible_agents[0]])
            assert info["reconstructed"].dtype == bool
    same(trace, parallel_rollout(MultiCameraEnv(cfg), seed=3), "same seed, same trajectory")
    assert not _equal(trace, parallel_rollout(MultiCameraEnv(cfg), seed=4))
    returns_stay_and_scribbles_do_nothing(parallel_rollout, lambda: MultiCameraEnv(cfg), 5)
    check_reset_randomises(env)


# ---- the batched env (MuJoCo Warp on the CPU) ------------------------------------------------

def batched_rollout(preset: str, seed: int, worlds: int = 2, steps: int = STEPS + 2,
                    hostile: bool = False):
    import torch

    from amot_mj.envs.warp import BatchedMultiCameraEnv

    env = BatchedMultiCameraEnv(cfg_of(preset, detector="none"), worlds, "cpu")
    p = env.physics
    inner = [p._qpos, p._qvel, p._ctrl, p._mocap, p._cam_xpos, p._cam_xmat,
             env.grid_idx, env.waypoints, env.t]
    rng = np.random.default_rng(seed)

    def own(x):  # tensors returned share no storage with the env's
        for v in (x.values() if isinstance(x, dict) else [x]):
            if isinstance(v, torch.Tensor):
                assert not any(v.untyped_storage().data_ptr() == b.untyped_storage().data_ptr()
                               for b in inner)
        return {k: v.clone() for k, v in x.items()} if isinstance(x, dict) else x.clone()

    obs, info = env.reset(seed=seed)
    trace = [(own(obs), own(info))]
    for _ in range(steps):
        a = torch.as_tensor(rng.integers(0, 9, size=(worlds, env.n)))
        obs, reward, term, trunc, info = env.step(a)
        trace.append((own(obs), own(reward), own(term), own(trunc), own(info)))
        if hostile:
            scribble_torch(obs, reward, info)
    return env, trace


def scribble_torch(*xs) -> None:
    for x in xs:
        for v in (x.values() if isinstance(x, dict) else [x]):
            v.fill_(7.0 if v.dtype.is_floating_point else 1)


def torch_equal(a, b) -> bool:
    import torch

    if isinstance(a, dict):
        return a.keys() == b.keys() and all(torch_equal(a[k], b[k]) for k in a)
    if isinstance(a, (tuple, list)):
        return len(a) == len(b) and all(torch_equal(x, y) for x, y in zip(a, b, strict=True))
    return a.dtype == b.dtype and a.shape == b.shape and bool(torch.equal(a, b))


@pytest.mark.slow
@pytest.mark.parametrize("preset", ALL_PRESETS)
def test_batched_env_on_cpu(preset):
    pytest.importorskip("mujoco_warp")
    if preset in OCCLUDER_PRESETS:  # documented: it refuses the occluder worlds in one line
        with pytest.raises(ValueError, match="occluders"):
            batched_rollout(preset, 0)
        return
    env, trace = batched_rollout(preset, 3)
    box = MultiCameraEnv(cfg_of(preset)).observation_space("cam0")
    for out in trace:
        obs = out[0].numpy()
        assert np.isfinite(obs).all() and all(box.contains(o) for o in obs.reshape(-1, *box.shape))
        if len(out) == 5:
            r = out[1].double().numpy()
            assert np.isfinite(r).all() and (r >= 0).all() and (r <= 1).all()
    assert bool(trace[STEPS][3].all())  # the episodes end after episode_steps
    # same seed, same trajectory, also when every returned tensor is overwritten
    assert torch_equal(trace, batched_rollout(preset, 3, hostile=True)[1])
    other = batched_rollout(preset, 4)[1]
    assert not torch_equal(trace[0][0], other[0][0])  # reset randomises
    assert not torch_equal(trace[0][0][0], trace[0][0][1])  # and every world differs
