"""The World with layouts as data: many worlds, each with its own cameras, targets and mounts,
step exactly as each would alone; layouts are drawn from the reset's own generator."""

from __future__ import annotations

import numpy as np
import pytest

from amot_mj.config import load_config
from amot_mj.errors import ConfigError
from amot_mj.layouts import Layout, sample_layout
from amot_mj.sim.simulation import Simulation
from amot_mj.sim.world import World

RANDOM = {"n": [3, 8], "m": [3, 10], "mounts": "random"}


def state_of(sim, g):
    return [sim.joint_angles, sim.target_pos, sim.waypoints, sim.grid_idx, np.array(sim.t),
            g.yaw, g.pitch, g.dist, g.covered, g.tri, np.array(list(g.metrics.values()))]


EVENTS = {"camera_failure_rate": 0.03, "target_leave_rate": 0.03, "target_enter_rate": 0.05}


@pytest.mark.parametrize("events", [{}, EVENTS], ids=["layouts", "layouts and events"])
def test_a_world_of_64_layouts_gives_each_world_what_a_world_of_one_gives(events):
    cfg = load_config("n4m5", layout=RANDOM, episode_steps=40, camera_init="random", **events)
    layouts = [sample_layout(cfg.layout, np.random.default_rng(100 + k), cfg.arena_size)
               for k in range(64)]
    assert len({(lay.n, lay.m) for lay in layouts}) > 20  # many different layouts in one World
    sims = [Simulation(cfg) for _ in range(64)]
    world = World.join(sims)
    alone = [Simulation(cfg) for _ in range(64)]
    for k, lay in enumerate(layouts):
        for s in (sims[k], alone[k]):
            s.set_layout(lay)
            s.reset(np.random.default_rng(k), init="random")
    assert not world.full and world.E == 64
    actions = np.random.default_rng(1).integers(0, 9, size=(60, 64, sims[0].n))
    for t, a in enumerate(actions):
        if t == 40:  # every world starts its next episode
            for k in range(64):
                for s in (sims[k], alone[k]):
                    s.reset(np.random.default_rng(1000 + k))
        moved = world.step(a)
        g = world.observe()
        for k, s in enumerate(alone):
            assert np.array_equal(moved[k], s.step(a[k]))
            want, got = state_of(s, s.observe()), state_of(sims[k], g.world(k))
            for x, y in zip(want, got, strict=True):
                assert x.dtype == y.dtype and np.array_equal(x, y), (t, k)
    if events:
        return
    # absent cameras never move, absent targets never walk or count
    for k, lay in enumerate(layouts):
        s = alone[k]
        assert np.array_equal(s.grid_idx[lay.n:, 0], np.zeros(s.n - lay.n, dtype=np.int64))
        assert not s.observe().covered[:, lay.m:].any() and not s.observe().covered[lay.n:].any()
        assert (s.target_pos[lay.m:, :2] == -cfg.arena_size).all()


def test_the_same_seed_gives_the_same_layout_and_the_mounts_keep_their_spacing():
    cfg = load_config("n4m5", layout={**RANDOM, "spacing": 20.0})
    draw = [sample_layout(cfg.layout, np.random.default_rng(s), 100.0) for s in (7, 7, 8)]
    assert draw[0] == draw[1] and draw[0] != draw[2]
    for lay in draw:
        pts = np.array(lay.mounts)
        d = np.linalg.norm(pts[:, None] - pts[None], axis=-1)[np.triu_indices(lay.n, 1)]
        assert (d >= 20.0).all() and ((pts == 0) | (pts == 100)).any(axis=1).all()


@pytest.mark.parametrize(("layout", "match"), [
    ({"n": [3, 20], "m": [3, 4]}, "layout.n"),
    ({"n": [5, 3], "m": [3, 4]}, "layout.n"),
    ({"n": [3, 4], "m": [0, 4]}, "layout.m"),
    ({"n": [3, 4], "m": [3, 4], "mounts": "ring"}, "layout.mounts"),
    ({"n": [3, 4], "m": [3, 4], "spacing": -1}, "layout.spacing"),
    ({"n": [3, 16], "m": [3, 4], "mounts": "random", "spacing": 30}, "cannot sit"),
    ({"n": [3, 4], "m": [3, 4], "extra": 1}, "unknown key"),
    ([3, 4], "must be null or a mapping"),
])
def test_a_bad_layout_is_refused_by_name(layout, match):
    with pytest.raises(ConfigError, match=match):
        load_config("n4m5", layout=layout)


def test_a_layout_larger_than_the_world_is_refused():
    sim = Simulation(load_config("n4m5"))
    with pytest.raises(ConfigError, match="does not fit"):
        sim.set_layout(Layout(5, 3, tuple((float(i), 0.0) for i in range(5))))


def test_a_config_with_a_layout_round_trips_through_json():
    from amot_mj.config import from_json

    cfg = load_config("n4m5", layout=RANDOM)
    assert from_json(cfg.to_json()) == cfg and cfg.layout.capacity == (8, 10)


def test_events_fail_cameras_and_move_targets_in_and_out():
    from amot_mj.layouts import perimeter_mounts

    cfg = load_config("n4m5", layout={"n": [6, 6], "m": [3, 10]}, episode_steps=200, **EVENTS)
    sim = Simulation(cfg)
    sim.set_layout(Layout(6, 3, perimeter_mounts(6, 100.0)))
    sim.reset(np.random.default_rng(5))
    cams, targets, grids = [], [], []
    for _ in range(200):
        sim.step(np.full(sim.n, 8))  # pan and tilt up, every step
        g = sim.observe()
        cams.append(sim.cams_present.copy())
        targets.append(sim.targets_present.copy())
        grids.append(sim.grid_idx.copy())
        assert not g.covered[~sim.cams_present].any() and not g.covered[:, ~sim.targets_present].any()
        assert (sim.target_pos[~sim.targets_present, :2] == -100.0).all()
    cams, targets, grids = np.array(cams), np.array(targets), np.array(grids)
    assert cams[0].sum() >= 5 and cams[-1].sum() < cams[0].sum()  # cameras failed, for good
    assert (np.diff(cams.astype(int), axis=0) <= 0).all()
    for i in np.flatnonzero(~cams[-1]):  # a failed camera holds its setpoint from then on
        t = np.flatnonzero(~cams[:, i])[0]
        assert (grids[t:, i] == grids[t, i]).all()
    assert targets[:, 3:].any() and (~targets[:, :3]).any()  # free slots entered, others left
    sim.reset(np.random.default_rng(5))  # the next episode starts from the layout again
    assert sim.cams_present.all() and sim.targets_present.tolist() == [True] * 3 + [False] * 7


# VecMultiCamera takes a layout distribution (tests/test_mappo_entity.py), not events
@pytest.mark.parametrize("make,over", [(make, over) for make in ("ExecutorEnv", "CoordinatorEnv",
                                                                 "VecMultiCamera")
                                       for over in ({"layout": RANDOM},
                                                    {"camera_failure_rate": 0.1})
                                       if not (make == "VecMultiCamera" and "layout" in over)])
def test_what_models_one_fixed_layout_refuses_layouts_and_events(make, over):
    from amot_mj.envs import CoordinatorEnv, ExecutorEnv
    from amot_mj.marl.team_envs import VecMultiCamera

    cfg = load_config("n4m5", **over)
    build = {"ExecutorEnv": lambda: ExecutorEnv(cfg, 2), "CoordinatorEnv": lambda: CoordinatorEnv(cfg),
             "VecMultiCamera": lambda: VecMultiCamera(cfg, 2, seed=0)}[make]
    # CoordinatorEnv takes them with its entity features (tests/test_entity.py)
    with pytest.raises(ConfigError, match="features='entity'" if make == "CoordinatorEnv"
                       else "MultiCameraEnv"):
        build()


def test_joining_keeps_each_simulations_layout_events_and_episode():
    cfg = load_config("n4m5", layout=RANDOM, episode_steps=50, **EVENTS)
    sims = [Simulation(cfg) for _ in range(3)]
    for k, s in enumerate(sims):  # layouts set and episodes begun before the World is made
        s.set_layout(sample_layout(cfg.layout, np.random.default_rng(k), 100.0))
        s.reset(np.random.default_rng(10 + k))
        s.step(np.full(s.n, 4))
    before = [(s.cams_present.copy(), s.targets_present.copy(), s.t, s.waypoints.copy())
              for s in sims]
    world = World.join(sims)
    for s, (cams, targets, t, way) in zip(sims, before, strict=True):
        assert (s.cams_present == cams).all() and (s.targets_present == targets).all()
        assert s.t == t and (s.waypoints == way).all() and s.world is world
    for s in sims:  # a reset restores the layout's cameras and targets, not every slot
        s.reset(np.random.default_rng(0))
    assert [int(s.targets_present.sum()) for s in sims] == [
        sample_layout(cfg.layout, np.random.default_rng(k), 100.0).m for k in range(3)]


def _failures(cfg, seeds):
    from amot_mj.envs import MultiCameraEnv

    env = MultiCameraEnv(cfg)
    out = []
    for seed in seeds:
        env.reset(seed=seed)
        layout = env.sim.cams_present.copy()
        fail = None
        while env.agents:
            _, _, _, truncs, _ = env.step({a: 4 for a in env.agents})
            gone = np.flatnonzero(layout & ~env.sim.cams_present)
            if fail is None and len(gone):
                fail = (env.sim.t, tuple(gone.tolist()))
            if any(truncs.values()):
                break
        out.append((fail, int((layout & ~env.sim.cams_present).sum()), tuple(layout.tolist())))
    return out


def test_camera_failures_fail_that_many_present_cameras_at_a_uniform_step():
    cfg = load_config("n6m6", camera_failures=1, episode_steps=40)
    runs = _failures(cfg, range(12))
    assert all(count == 1 and fail is not None for fail, count, _ in runs)
    steps = [fail[0] for fail, _, _ in runs]
    assert all(1 <= s <= 39 for s in steps) and len(set(steps)) > 3
    assert len({fail[1] for fail, _, _ in runs}) > 2  # the failing camera varies
    assert runs == _failures(cfg, range(12))  # same seeds, same failures
    two = _failures(load_config("n6m6", camera_failures=2, episode_steps=40), range(4))
    assert all(count == 2 for _, count, _ in two)
    lay = load_config("n4m5", camera_failures=1, episode_steps=30,
                      layout={"n": [3, 8], "m": [3, 10]})
    for fail, count, layout in _failures(lay, range(6)):  # a present camera, never a padded one
        assert count == 1 and all(layout[c] for c in fail[1])
