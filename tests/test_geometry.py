import math

import numpy as np
import pytest

from amot_mj import geometry, metrics

HX, HY = math.radians(30), math.radians(16.875)
DOWN = np.eye(3).reshape(1, 9)  # camera -z = world -z: looking straight down
# Looking along world +x: camera x (image right) = -y, camera y (image up) = +z, camera z = -x.
FORWARD = np.array([[0, 0, -1], [-1, 0, 0], [0, 1, 0]], dtype=float).reshape(1, 9)


def angles(xmat, target, pos=(0.0, 0.0, 0.0)):
    yaw, pitch, dist = geometry.relative_angles(np.array([pos]), xmat, np.array([target]))
    return yaw[0, 0], pitch[0, 0], dist[0, 0]


def covered(xmat, target, pos=(0.0, 0.0, 0.0), metric="ground"):
    cam = np.array([pos])
    t = np.array([target])
    yaw, pitch, _ = geometry.relative_angles(cam, xmat, t)
    rng = geometry.viewing_range(cam, t, metric)
    return bool(geometry.coverage_matrix(yaw, pitch, rng, HX, HY, 70.0)[0, 0])


def test_on_axis():
    yaw, pitch, dist = angles(DOWN, (0, 0, -10))
    assert yaw == 0 and pitch == 0 and dist == pytest.approx(10)
    assert covered(DOWN, (0, 0, -10))


def test_signs():
    yaw, pitch, _ = angles(FORWARD, (10, -1, 0))  # to the camera's right (world -y)
    assert yaw > 0 and pitch == pytest.approx(0)
    yaw, pitch, _ = angles(FORWARD, (10, 0, 1))  # above
    assert pitch > 0 and yaw == pytest.approx(0)


@pytest.mark.parametrize("deg,inside", [(29.9, True), (30.1, False)])
def test_horizontal_edge(deg, inside):
    target = (10, -10 * math.tan(math.radians(deg)), 0)
    assert math.degrees(angles(FORWARD, target)[0]) == pytest.approx(deg)
    assert covered(FORWARD, target) is inside


@pytest.mark.parametrize("deg,inside", [(16.8, True), (16.95, False)])
def test_vertical_edge(deg, inside):
    target = (10, 0, 10 * math.tan(math.radians(deg)))
    assert covered(FORWARD, target) is inside


def test_behind_camera():
    assert not covered(FORWARD, (-10, 0, 0))
    assert abs(angles(FORWARD, (-10, 0, 0))[0]) == pytest.approx(math.pi)


def test_range_ground_and_euclidean():
    assert covered(FORWARD, (70, 0, 0))
    assert not covered(FORWARD, (70.01, 0, 0))
    # From height 50, a target 30 below and 65 away on the ground: ground distance 65 is in
    # range, 3D distance 71.6 is not. The camera looks straight at it.
    a = math.atan2(30, 65)
    f, up = np.array([math.cos(a), 0, -math.sin(a)]), np.array([math.sin(a), 0, math.cos(a)])
    xmat = np.stack([np.array([0.0, -1, 0]), up, -f], axis=1).reshape(1, 9)
    pos, target = (0, 0, 50), (65, 0, 20)
    assert angles(xmat, target, pos)[0] == pytest.approx(0, abs=1e-9)
    assert covered(xmat, target, pos=pos, metric="ground")
    assert not covered(xmat, target, pos=pos, metric="euclidean")


def test_triangulation_known_angles():
    cams = np.array([[10.0, 0, 0], [0, 10.0, 0], [10.0, 10.0, 0]])
    tri = geometry.triangulation_angles(cams, np.zeros((1, 3)))
    assert math.degrees(tri[0, 1, 0]) == pytest.approx(90)
    assert math.degrees(tri[0, 2, 0]) == pytest.approx(45)
    assert tri[0, 0, 0] == pytest.approx(0, abs=1e-6)
    assert np.allclose(tri, tri.transpose(1, 0, 2))


def test_metrics_hand_worked():
    cams = np.array([[10.0, 0, 0], [0, 10.0, 0], [10.0, 10.0, 0]])
    targets = np.zeros((3, 3))
    tri = geometry.triangulation_angles(cams, targets)
    cov = np.array([[1, 1, 1],   # camera 0 covers all
                    [0, 1, 0],   # camera 1 covers target 1 -> 90 deg pair with camera 0
                    [1, 0, 0]],  # camera 2 covers target 0 -> 45 deg pair with camera 0
                   dtype=bool)
    s = geometry.target_scores(cov, tri)
    assert s == pytest.approx([0.5, 1.0, 0.0])
    met = metrics.compute(cov, tri)
    assert met["vdm2c"] == pytest.approx(0.5)
    assert met["m2c"] == pytest.approx(2 / 3)
    assert met["coverage"] == pytest.approx(1.0)


def test_batched_matches_loop():
    rng = np.random.default_rng(0)
    cams = rng.uniform(0, 100, (4, 3))
    xm = np.stack([np.linalg.qr(rng.normal(size=(3, 3)))[0] for _ in range(4)]).reshape(4, 9)
    targets = rng.uniform(0, 100, (5, 3))
    yaw, pitch, dist = geometry.relative_angles(cams, xm, targets)
    for i in range(4):
        for j in range(5):
            c = xm[i].reshape(3, 3).T @ (targets[j] - cams[i])
            assert yaw[i, j] == pytest.approx(math.atan2(c[0], -c[2]))
            assert pitch[i, j] == pytest.approx(math.atan2(c[1], -c[2]))
            assert dist[i, j] == pytest.approx(np.linalg.norm(c))


def test_angle_reward():
    r = geometry.angle_reward(np.radians([0.0, 15.0, -15.0, 29.99, 30.0, 40.0]), HX)
    assert r == pytest.approx([1.0, 0.5, 0.5, 1 - 29.99 / 30, -1.0, -1.0])


def test_angle_reward_on_a_float_is_the_array_path_bit_for_bit():
    """The scalar path (one Python float) is the same IEEE arithmetic as the array path, and the
    executor's mean over k < 8 targets on floats equals the (2, k) array sum, for every k that
    takes either path."""
    from amot_mj.config import load_config
    from amot_mj.envs.executor import _mean_angle_rewards

    rng = np.random.default_rng(3)
    angles = rng.uniform(-1.2, 1.2, size=4000)
    angles[:4] = [0.0, -0.0, HX, -HX]  # the edges: exactly alpha_max is outside
    arr = geometry.angle_reward(angles, HX)
    assert [geometry.angle_reward(float(a), HX) for a in angles] == arr.tolist()
    cfg = load_config("n4m5")
    hx, hy = (cfg.executor_alpha * h for h in cfg.half_fov)
    for k in range(1, 12):
        for _ in range(200):
            yaw, pitch = rng.uniform(-1.0, 1.0, size=(2, k))
            got = _mean_angle_rewards(yaw, pitch, cfg)
            both = np.stack([geometry.angle_reward(yaw, hx), geometry.angle_reward(pitch, hy)])
            assert got == (both.sum(axis=1) / k).tolist()


def test_the_sensing_core_is_batched_and_the_oracle_senses_through_it():
    """observe_state over a leading batch dimension equals one call per instant, with and
    without the visibility hook; the Oracle's per-pose coverage is the same rule."""
    from amot_mj.config import load_config
    from amot_mj.policies.oracle import OracleSolver
    from amot_mj.sim import Simulation
    from amot_mj.sim.core import observe_state

    cfg = load_config("n4m5-occ")
    sim = Simulation(cfg)
    xs, ms, ps, vs = [], [], [], []
    for t in range(6):
        sim.reset(np.random.default_rng(t), init="random")
        xs.append(sim.cam_xpos.copy())
        ms.append(sim.cam_xmat.copy())
        ps.append(sim.target_pos.copy())
        vs.append(sim.line_of_sight())
    batch = observe_state(cfg, np.array(xs), np.array(ms), np.array(ps), np.array(vs))
    for t in range(6):
        one = observe_state(cfg, xs[t], ms[t], ps[t], vs[t])
        assert np.array_equal(batch.covered[t], one.covered)
        assert np.allclose(batch.tri[t], one.tri)
        for k, v in one.metrics.items():
            assert isinstance(v, float) and batch.metrics[k][t] == pytest.approx(v, abs=1e-12)
    solver = OracleSolver(sim)
    solver.solve(ps[-1])
    for p in (0, 17, len(solver.grid) - 1):
        per_pose = observe_state(cfg, solver.cam_xpos, solver.pose_xmat[p], ps[-1],
                                 sim.line_of_sight(ps[-1], solver.cam_xpos))
        bits = per_pose.covered.astype(np.int64) @ solver.bits
        from amot_mj.sim.core import coverage

        *_, cov = coverage(cfg, solver.cam_xpos[None], solver.pose_xmat, ps[-1],
                           sim.line_of_sight(ps[-1], solver.cam_xpos)[None])
        assert np.array_equal(cov[p].astype(np.int64) @ solver.bits, bits)
