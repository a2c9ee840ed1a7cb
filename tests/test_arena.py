import math

import mujoco
import numpy as np
import pytest
from dm_control import mujoco as dm_mujoco

from amot_mj.config import TABLE1_PRESETS, load_config
from amot_mj.sim import Simulation, camera_name


@pytest.mark.parametrize("preset", TABLE1_PRESETS)
def test_preset_builds_and_steps_clean(preset):
    cfg = load_config(preset)
    sim = Simulation(cfg)
    m = sim.model
    assert m.ncam == cfg.n_cameras + 1  # the rigs' cameras and the overview
    for i in range(cfg.n_cameras):
        # camera i rides rig i's tilt link; rig i's servos drive rig i's own joints
        cam = m.camera(camera_name(i))
        assert m.cam_bodyid[cam.id] == m.body(f"rig{i}/tilt_link").id
        for axis in ("pan", "tilt"):
            joint, act = m.joint(f"rig{i}/{axis}"), m.actuator(f"rig{i}/{axis}")
            assert m.actuator_trnid[act.id, 0] == joint.id
            assert m.jnt_bodyid[joint.id] == m.body(f"rig{i}/{axis}_link").id
    assert sorted(m.cam_bodyid[sim.cam_ids].tolist()) == sorted(set(m.cam_bodyid[sim.cam_ids]))
    for j in range(cfg.n_targets):
        body = m.body(f"target{j}")
        assert body.mocapid[0] == j and m.geom_bodyid[m.geom(f"target{j}").id] == body.id
    rng = np.random.default_rng(0)
    sim.reset(rng)
    actions_rng = np.random.default_rng(1)
    jr = m.jnt_range[[m.joint(f"rig{i}/{a}").id for i in range(sim.n) for a in ("pan", "tilt")]]
    lo, hi = jr[:, 0].reshape(-1, 2), jr[:, 1].reshape(-1, 2)
    # the hard limits are 1 deg outside the configured (servo) ranges
    assert np.allclose(hi[:, 1], np.radians(cfg.tilt_range_deg[1] + 1))
    for _ in range(1000):
        sim.step(actions_rng.integers(0, 9, size=sim.n))
        obs = sim.observe()
        q = sim.joint_angles
        assert np.all(q >= lo) and np.all(q <= hi)
        p = sim.target_pos
        assert np.all(p[:, :2] >= 0) and np.all(p[:, :2] <= cfg.arena_size)
        for v in obs.metrics.values():
            assert 0.0 <= v <= 1.0
    assert np.all(np.isfinite(sim.data.qpos)) and np.all(np.isfinite(sim.data.qvel))
    assert all(w.number == 0 for w in sim.data.warning), [w.number for w in sim.data.warning]


def test_servo_tracks_setpoint():
    cfg = load_config("n6m6")
    sim = Simulation(cfg)
    sim.reset(np.random.default_rng(0))
    rng = np.random.default_rng(2)
    worst = 0.0
    for _ in range(400):
        sim.step(rng.integers(0, 9, size=sim.n))
        worst = max(worst, float(np.abs(sim.joint_angles - sim.setpoints).max()))
    print(f"\nworst servo error after one control step: {math.degrees(worst):.3f} deg")
    assert math.degrees(worst) < 0.5


def test_camera_position_fixed_and_home_looks_at_centre():
    cfg = load_config("n4m5")
    sim = Simulation(cfg)
    sim.reset(np.random.default_rng(0))
    for i, (x, y) in enumerate(cfg.mounts):
        assert np.allclose(sim.cam_xpos[i], (x, y, cfg.camera_height))
        axis = -sim.cam_xmat[i].reshape(3, 3)[:, 2]  # optical axis in world
        to_centre = np.array([50 - x, 50 - y])
        assert np.degrees(np.arccos(axis[:2] @ to_centre / np.linalg.norm(axis[:2]) / 50)) < 1e-6


def test_xml_round_trip_plain_mujoco_and_dm_control(tmp_path):
    sim = Simulation(load_config("n6m5"))
    path = tmp_path / "arena.xml"
    path.write_text(sim.xml)
    m2 = mujoco.MjModel.from_xml_path(str(path))
    assert (m2.nq, m2.nu, m2.nmocap, m2.ncam) == (sim.model.nq, sim.model.nu, 5, 7)
    physics = dm_mujoco.Physics.from_xml_string(sim.xml)
    physics.forward()
    assert physics.named.data.cam_xpos["rig1/cam1"] == pytest.approx([100.0, 0.0, 50.0])
    assert "rig0/pan" in physics.named.data.qpos.axes.row.names
