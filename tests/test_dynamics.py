"""What actions, targets, mounts and observation features do, measured in the simulation."""

import math

import numpy as np
import pytest

from amot_mj.config import TABLE1_PRESETS, load_config
from amot_mj.encoding import encode_actions, max_covered_distance_feature
from amot_mj.envs import ExecutorEnv, MultiCameraEnv
from amot_mj.sim import Simulation

PAN_LEFT, PAN_RIGHT = int(encode_actions(1, 0)), int(encode_actions(-1, 0))
TILT_UP, TILT_DOWN = int(encode_actions(0, 1)), int(encode_actions(0, -1))


def axis(sim, i=0):
    """Optical axis of camera i in world coordinates."""
    return -sim.cam_xmat[i].reshape(3, 3)[:, 2]


def test_action_directions():
    cfg = load_config("n4m5")
    sim = Simulation(cfg)
    sim.reset(np.random.default_rng(0))
    assert (PAN_LEFT, PAN_RIGHT, TILT_UP, TILT_DOWN) == (7, 1, 5, 3)
    a0 = axis(sim)
    sim.step(np.full(sim.n, PAN_LEFT))
    a1 = axis(sim)
    turn = math.degrees(math.atan2(a1[1], a1[0]) - math.atan2(a0[1], a0[0]))
    assert turn == pytest.approx(cfg.step_deg, abs=0.3)  # counter-clockwise seen from above
    sim.step(np.full(sim.n, PAN_RIGHT))
    sim.step(np.full(sim.n, PAN_RIGHT))
    a2 = axis(sim)
    turn = math.degrees(math.atan2(a2[1], a2[0]) - math.atan2(a0[1], a0[0]))
    assert turn == pytest.approx(-cfg.step_deg, abs=0.3)
    z0 = axis(sim)[2]
    sim.step(np.full(sim.n, TILT_UP))
    elev = math.degrees(math.asin(axis(sim)[2]) - math.asin(z0))
    assert elev == pytest.approx(cfg.step_deg, abs=0.3)  # tilt +1 turns up
    sim.step(np.full(sim.n, TILT_DOWN))
    assert math.degrees(math.asin(axis(sim)[2]) - math.asin(z0)) == pytest.approx(0.0, abs=0.3)


def test_no_cost_at_a_joint_limit():
    env = ExecutorEnv(load_config("n4m5", executor_init="home"), k=1)
    env.reset(seed=0)
    limit = env.sim.pan_lim[1]
    costs = []
    for _ in range(limit + 3):
        _, _, _, _, info = env.step(PAN_LEFT)
        costs.append(info["reward_cost"])
    assert env.sim.pan_idx[0] == limit
    assert costs[:limit] == [-env.cfg.beta] * limit  # one axis moved each step
    assert costs[limit:] == [0.0, 0.0, 0.0]  # pushing against the limit moves nothing, costs nothing
    _, _, _, _, info = env.step(int(encode_actions(1, 1)))  # pan blocked, tilt moves: one axis
    assert info["reward_cost"] == pytest.approx(-env.cfg.beta)


def test_targets_walk_at_their_speed_and_redraw_waypoints_on_arrival():
    cfg = load_config("n4m5", target_speed=7.0)
    sim = Simulation(cfg)
    sim.reset(np.random.default_rng(3))
    lo, hi = cfg.waypoint_margin, cfg.arena_size - cfg.waypoint_margin
    arrivals = 0
    for _ in range(300):
        before = sim.target_pos.copy()
        goal = sim.waypoints.copy()
        sim.step(np.full(sim.n, 4))
        after = sim.target_pos
        step = np.linalg.norm(after[:, :2] - before[:, :2], axis=1)
        to_goal = np.linalg.norm(goal - before[:, :2], axis=1)
        arrived = to_goal <= cfg.target_speed
        assert np.allclose(step[~arrived], cfg.target_speed, atol=1e-9)
        assert np.allclose(after[arrived, :2], goal[arrived])  # stops exactly on the waypoint
        # and draws the next one at once
        assert np.all(np.linalg.norm(sim.waypoints[arrived] - goal[arrived], axis=1) > 0)
        assert np.array_equal(sim.waypoints[~arrived], goal[~arrived])
        assert np.all(sim.waypoints >= lo) and np.all(sim.waypoints <= hi)
        assert np.allclose(after[:, 2], cfg.target_height / 2)
        arrivals += int(arrived.sum())
    assert arrivals > 20


def test_executor_mounts_cover_the_whole_perimeter():
    cfg = load_config("n4m5")
    env = ExecutorEnv(cfg, k=1)
    sides, s = set(), cfg.arena_size
    for seed in range(120):
        env.reset(seed=seed)
        x, y, z = env.sim.cam_xpos[0]
        assert z == pytest.approx(cfg.camera_height)
        assert min(x, y, s - x, s - y) == pytest.approx(0.0, abs=1e-9)  # on the boundary
        sides.add(int(np.argmin([y, s - x, s - y, x])))
        a = axis(env.sim)
        to_centre = np.array([s / 2 - x, s / 2 - y])
        cos = a[:2] @ to_centre / np.linalg.norm(a[:2]) / np.linalg.norm(to_centre)
        if env.sim.pan_idx[0] == 0:
            assert cos == pytest.approx(1.0, abs=1e-9)  # home yaw looks at the centre
    assert sides == {0, 1, 2, 3}
    env = ExecutorEnv(cfg.replace(executor_mounts="config"), k=1)
    for seed in range(20):
        env.reset(seed=seed)
        assert tuple(np.round(env.sim.cam_xpos[0][:2], 9)) in cfg.mounts


@pytest.mark.parametrize("preset", TABLE1_PRESETS)
def test_observation_features_mean_what_the_docs_say(preset):
    cfg = load_config(preset)
    env = MultiCameraEnv(cfg.replace(camera_init="random", episode_steps=200))
    bound = max_covered_distance_feature(cfg)
    dh = cfg.camera_height - cfg.target_height / 2
    assert bound == pytest.approx(math.hypot(cfg.max_range, dh) / cfg.max_range)
    top = 0.0
    rng = np.random.default_rng(0)
    for seed in range(3):
        env.reset(seed=seed)
        while env.agents:
            rp, g = env.rp, env.geometry
            inside = (np.abs(rp[..., 0]) < 1) & (np.abs(rp[..., 1]) < 1)
            ground = np.linalg.norm(env.sim.target_pos[None, :, :2]
                                    - env.sim.cam_xpos[:, None, :2], axis=-1)
            assert np.array_equal(g.covered, inside & (ground <= cfg.max_range))
            d3 = np.linalg.norm(env.sim.target_pos[None] - env.sim.cam_xpos[:, None], axis=-1)
            assert np.allclose(rp[..., 2], d3 / cfg.max_range, rtol=1e-6)
            if g.covered.any():
                top = max(top, float(rp[..., 2][g.covered].max()))
            env.step({a: int(x) for a, x in zip(env.agents, rng.integers(0, 9, env.sim.n),
                                                strict=True)})
    assert 1.0 < top <= bound + 1e-6  # covered targets do reach past 1 under the ground range


def coverable_by_one_pose(sim) -> bool:
    from amot_mj.sim.core import observe_state

    pts = sim.target_pos.copy()
    for pan in range(sim.pan_lim[0], sim.pan_lim[1] + 1):
        for tilt in range(sim.tilt_lim[0], sim.tilt_lim[1] + 1):
            xpos, xmat = sim.pose_frame(0, pan, tilt)
            if observe_state(sim.cfg, xpos, xmat, pts).covered.all():
                return True
    return False


@pytest.mark.parametrize("k", [2, 5])
def test_coverable_executor_targets_fit_one_pose(k):
    cfg = load_config("n4m5")
    cov = ExecutorEnv(cfg.replace(executor_targets="coverable"), k=k)
    anywhere = ExecutorEnv(cfg, k=k)
    hits = {"coverable": 0, "anywhere": 0}
    for seed in range(8):
        cov.reset(seed=seed)
        hits["coverable"] += coverable_by_one_pose(cov.sim)
        anywhere.reset(seed=seed)
        hits["anywhere"] += coverable_by_one_pose(anywhere.sim)
    assert hits["coverable"] == 8
    if k == 5:
        assert hits["anywhere"] <= 4  # uniform sets of five rarely fit one view


def test_the_core_runs_over_numpy_and_torch_alike():
    """The setpoint clip and the target walk of amot_mj.sim.core are array-namespace code:
    torch tensors (float64) give NumPy's numbers exactly, arrivals included."""
    torch = pytest.importorskip("torch")
    from amot_mj.sim import core

    rng = np.random.default_rng(0)
    grid = rng.integers(-40, 40, size=(5, 4, 2))
    steps = rng.integers(-1, 2, size=(5, 4, 2))
    lo, hi = np.array([-36, -18]), np.array([36, 5])
    a = core.clip_setpoints(grid, steps, lo, hi)
    b = core.clip_setpoints(*map(torch.as_tensor, (grid, steps, lo, hi)), xp=torch)
    assert all(np.array_equal(x, y.numpy()) for x, y in zip(a, b, strict=True))
    assert (a[0] >= lo).all() and (a[0] <= hi).all() and a[1].max() == 2
    pos = rng.uniform(0, 100, (3, 6, 2))
    way = pos + rng.uniform(-2, 2, (3, 6, 2))
    for speed in (1.2, 0.01):  # with arrivals, and without (the fast path)
        a = core.walk_targets(pos, way, speed)
        b = core.walk_targets(torch.as_tensor(pos), torch.as_tensor(way), speed, xp=torch)
        assert np.array_equal(a[0], b[0].numpy())
        if a[1] is None:  # the fast path: nobody arrived, in both namespaces
            assert b[1] is None
            continue
        assert np.array_equal(a[1], b[1].numpy())
        assert np.array_equal(a[0][a[1]], way[a[1]])  # arrivals stop on the waypoint
    assert a[1] is None and core.walk_targets(pos, way, 1.2)[1].sum() > 0
