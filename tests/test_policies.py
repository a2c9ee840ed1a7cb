import itertools

import numpy as np
import pytest

import amot_mj
from amot_mj import geometry
from amot_mj.config import load_config
from amot_mj.control import ScriptedExecutor, select_assigned
from amot_mj.envs import MultiCameraEnv
from amot_mj.policies import OracleSolver, make_policy


def episode(env, policy, seed):
    obs, _ = env.reset(seed=seed)
    policy.reset(seed=seed)
    vals = []
    while env.agents:
        obs, _, _, _, infos = env.step(policy.act(obs))
        vals.append((policy.step_metrics() or infos["cam0"])["vdm2c"])
    return float(np.mean(vals))


def test_oracle_exact_against_brute_force():
    # Coarse grid so that every combination of poses can be enumerated directly.
    cfg = load_config("n4m5", n_cameras=3, n_targets=4, mounts=None, step_deg=15.0,
                      pan_range_deg=(-90, 90), tilt_range_deg=(-75, -15))
    env = MultiCameraEnv(cfg)
    solver = OracleSolver(env.sim)
    P = len(solver.grid)
    rng = np.random.default_rng(0)
    hx, hy = cfg.half_fov
    for _trial in range(4):
        targets = np.column_stack([rng.uniform(5, 95, (4, 2)), np.full(4, env.sim.z_target)])
        met, poses = solver.solve(targets)
        yaw, pitch, _ = geometry.relative_angles(solver.cam_xpos[None], solver.pose_xmat, targets)
        rng_ = geometry.viewing_range(solver.cam_xpos, targets)
        cov = geometry.coverage_matrix(yaw, pitch, rng_[None], hx, hy, cfg.max_range)
        tri = geometry.triangulation_angles(solver.cam_xpos, targets)
        combos = np.array(list(itertools.product(range(P), repeat=3)))  # every joint pose
        best = geometry.vdm2c(cov[combos, np.arange(3)], tri[None]).max()
        assert met["vdm2c"] == pytest.approx(best, abs=1e-12)
        # the returned poses achieve it
        idx = [int(np.flatnonzero((solver.grid == poses[i]).all(1))[0]) for i in range(3)]
        assert geometry.vdm2c(cov[idx, [0, 1, 2]], tri) == pytest.approx(best, abs=1e-12)


def test_oracle_margin_is_the_gap_to_the_best_other_combination_of_maximal_patterns():
    cfg = load_config("n4m5", n_cameras=3, n_targets=4, mounts=None, step_deg=15.0,
                      pan_range_deg=(-90, 90), tilt_range_deg=(-75, -15))
    env = MultiCameraEnv(cfg)
    rng = np.random.default_rng(1)
    hx, hy = cfg.half_fov
    bits = 1 << np.arange(4)
    seen_finite = False
    for _trial in range(6):
        targets = np.column_stack([rng.uniform(5, 95, (4, 2)), np.full(4, env.sim.z_target)])
        for chunk in (1, 2, 8192):  # the top two merged across chunks, or found in one
            solver = OracleSolver(env.sim, chunk=chunk)
            met, _ = solver.solve(targets)
            yaw, pitch, _ = geometry.relative_angles(solver.cam_xpos[None], solver.pose_xmat,
                                                     targets)
            cov = geometry.coverage_matrix(yaw, pitch, geometry.viewing_range(
                solver.cam_xpos, targets)[None], hx, hy, cfg.max_range)
            patterns = cov.astype(np.int64) @ bits  # (P, 3)
            maximal = []
            for i in range(3):
                u = set(patterns[:, i].tolist())
                maximal.append([p for p in u if not any(q != p and p | q == q for q in u)])
            tri = geometry.triangulation_angles(solver.cam_xpos, targets)
            vals = sorted((geometry.vdm2c((np.array(c)[:, None] & bits) != 0, tri)
                           for c in itertools.product(*maximal)), reverse=True)
            assert met["vdm2c"] == pytest.approx(vals[0], abs=1e-12)
            if len(vals) == 1:
                assert solver.last_margin == np.inf
            else:
                assert solver.last_margin == pytest.approx(vals[0] - vals[1], abs=1e-12)
                seen_finite = True
    assert seen_finite


def test_oracle_is_ceiling_of_greedy():
    env = MultiCameraEnv(load_config("n4m5", episode_steps=60))
    greedy, oracle = make_policy("greedy", env), make_policy("oracle", env)
    solver = OracleSolver(env.sim)
    obs, infos = env.reset(seed=1)
    greedy.reset(seed=1)
    for _ in range(60):
        obs, _, _, _, infos = env.step(greedy.act(obs))
        best, _ = solver.solve(env.sim.target_pos.copy())
        assert best["vdm2c"] >= infos["cam0"]["vdm2c"] - 1e-9
    assert episode(env, oracle, 2) >= episode(env, greedy, 2)


def test_greedy_beats_standing_still_and_is_deterministic():
    env = MultiCameraEnv(load_config("n4m5", episode_steps=150))
    greedy = make_policy("greedy", env)
    g = [episode(env, greedy, s) for s in range(3)]
    s = [episode(env, make_policy("fixed", env), s) for s in range(3)]
    assert np.mean(g) > np.mean(s)
    assert g == [episode(env, greedy, s) for s in range(3)]


def test_fixed_cameras_keep_their_initial_pose_all_episode():
    env = MultiCameraEnv(load_config("n4m5", episode_steps=30, camera_init="random"))
    fixed = make_policy("fixed", env)
    obs, _ = env.reset(seed=3)
    start = env.sim.data.qpos[[*env.sim.pan_qadr, *env.sim.tilt_qadr]].copy()
    assert np.abs(start).max() > 0.01  # random initial poses, not the home pose
    while env.agents:
        obs, *_ = env.step(fixed.act(obs))
        pose = env.sim.data.qpos[[*env.sim.pan_qadr, *env.sim.tilt_qadr]]
        np.testing.assert_allclose(pose, start, atol=1e-3)
    with pytest.raises(amot_mj.errors.UsageError, match="needs no trained weights"):
        make_policy("fixed", env, path="somewhere")
    with pytest.raises(amot_mj.errors.UsageError, match=r"takes no option \['foo'\]"):
        make_policy("fixed", env, foo=1)


def test_select_assigned_keeps_closest_to_axis():
    rp = np.zeros((1, 5, 3), dtype=np.float32)
    rp[0, :, 0] = [0.9, 0.1, 0.5, 0.05, 2.0]
    assign = np.array([[1, 1, 1, 1, 0]], dtype=bool)
    out = select_assigned(rp, assign, 2)
    assert out.tolist() == [[False, True, False, True, False]]
    assert select_assigned(rp, assign, 4).tolist() == assign.tolist()


def test_scripted_executor_turns_toward_assigned_and_idles_unassigned():
    cfg = load_config("n4m5")
    ex = ScriptedExecutor(cfg)
    rp = np.zeros((2, 2, 3), dtype=np.float32)
    rp[:, 0, :2] = [0.5, -0.5]  # target 0: right and below
    assign = np.array([[1, 0], [0, 0]], dtype=bool)
    a = ex.act(rp, assign)
    # right -> pan clockwise (-1), below -> tilt down (-1): a = 3 * 0 + 0 = 0; idle camera: 4
    assert a.tolist() == [0, 4]


def test_midrange_tracker_keeps_the_outlier_in_view():
    from amot_mj.control import toward

    # three targets at yaw -10, -10, +20 degrees: the mean (0) is inside the dead band, so the
    # mean tracker holds; the midrange (+5) needs a clockwise pan (-1). Pitch: -4, -4, +8: mean 0,
    # midrange +2 (inside the 2.5-degree dead band). An empty row holds in both.
    yaw = np.radians([[-10.0, -10.0, 20.0], [0.0, 0.0, 0.0]])
    pitch = np.radians([[-4.0, -4.0, 8.0], [0.0, 0.0, 0.0]])
    mask = np.array([[1, 1, 1], [0, 0, 0]], dtype=bool)
    db = np.radians(2.5)
    assert [x.tolist() for x in toward(yaw, pitch, mask, db)] == [[0, 0], [0, 0]]
    assert [x.tolist() for x in toward(yaw, pitch, mask, db, "midrange")] == [[-1, 0], [0, 0]]
    # one target: midrange and mean agree
    one = np.array([[True, False, False], [False, False, False]])
    pairs = zip(toward(yaw, pitch, one, db), toward(yaw, pitch, one, db, "midrange"), strict=True)
    assert all(np.array_equal(a, b) for a, b in pairs)
    with pytest.raises(ValueError, match="centre"):
        toward(yaw, pitch, mask, db, "median")
    with pytest.raises(ValueError, match="centre"):
        ScriptedExecutor(load_config("n4m5"), centre="median")


def test_make_policy_errors():
    env = MultiCameraEnv(load_config("n4m5"))
    with pytest.raises(ValueError, match="unknown method"):
        make_policy("nope", env)


def test_the_oracle_on_a_layout_is_the_oracle_of_that_fixed_arena():
    """With a layout distribution the arena is built for the largest layout: the Oracle follows
    each episode's mounts and counts only the cameras and targets present, so it solves exactly
    what the fixed arena of that layout (its n mounts, its m targets) solves."""
    from amot_mj.policies.oracle import OracleSolver
    from amot_mj.sim import Simulation

    cfg = load_config("n4m5", layout={"n": [2, 4], "m": [2, 5], "mounts": "random"})
    env = MultiCameraEnv(cfg)
    solver = OracleSolver(env.sim)
    seen = set()
    for seed in range(6):
        env.reset(seed=seed)
        lay = env.layout
        seen.add((lay.n, lay.m))
        fixed = Simulation(load_config("n4m5", n_cameras=lay.n, n_targets=lay.m,
                                       mounts=[list(p) for p in lay.mounts]))
        ref = OracleSolver(fixed)
        for _ in range(3):
            env.step({a: 4 for a in env.agents})
            pos = env.sim.target_pos.copy()
            got, poses = solver.solve(pos)
            want, want_poses = ref.solve(pos[:lay.m])
            assert got == want, (seed, lay)
            assert np.array_equal(solver.last_assignment[:lay.n, :lay.m], ref.last_assignment)
            assert not solver.last_assignment[lay.n:].any()
            assert not solver.last_assignment[:, lay.m:].any()
    assert len(seen) > 2  # the layouts did differ


@pytest.mark.parametrize("call, match", [
    (lambda env: make_policy(["hrl"], env), "name must be a str.*got list"),
    (lambda env: make_policy("greedy", None), "env must be an amot_mj.MultiCameraEnv.*NoneType"),
    (lambda env: make_policy("greedy", "n4m5"), "env must be.*got str"),
    (lambda env: make_policy("hrl", env, path=123), "path must be a str or os.PathLike.*int"),
    (lambda env: make_policy("hrl", env, path=b"runs"), "path must be.*bytes"),
    (lambda env: make_policy("mappo", env, bogus=1), "'mappo' takes no option.*bogus.*none"),
    (lambda env: make_policy("scripted", env, bogus=1), "'scripted' takes no option"),
    (lambda env: make_policy("greedy", env, bogus=1), "'greedy' takes no option.*bogus"),
])
def test_make_policy_names_a_wrong_argument(call, match):
    from amot_mj.errors import UsageError

    with pytest.raises(UsageError, match=match):
        call(MultiCameraEnv("n4m5"))


def test_make_policy_refuses_an_executor_env():
    from amot_mj.envs import ExecutorEnv
    from amot_mj.errors import UsageError

    with pytest.raises(UsageError, match="got ExecutorEnv"):
        make_policy("greedy", ExecutorEnv("n4m5"))
