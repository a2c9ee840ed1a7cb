"""The geometry's coverage agrees with MuJoCo's rendered frustum (segmentation renders)."""

import math

import numpy as np
import pytest

from amot_mj.config import load_config
from amot_mj.drawing.offscreen import make_renderer, segmentation_pixels
from amot_mj.sim import Simulation


@pytest.fixture(scope="module")
def sim_and_renderer():
    cfg = load_config("n4m7")
    sim = Simulation(cfg)
    renderer = make_renderer(sim.model, cfg.render_height, cfg.render_width)
    yield sim, renderer
    renderer.close()


def test_coverage_matches_segmentation(sim_and_renderer):
    sim, renderer = sim_and_renderer
    cfg = sim.cfg
    hx, hy = cfg.half_fov
    rng = np.random.default_rng(0)
    checked_in = checked_out = 0
    for trial in range(12):
        sim.reset(np.random.default_rng(trial), init="random")
        i = trial % sim.n
        cam = np.asarray(sim.cam_xpos[i])
        # Targets within range of camera i: half near its optical axis, half anywhere in range.
        axis = -np.asarray(sim.cam_xmat[i]).reshape(3, 3)[:, 2]
        hit = cam + axis * (-(cam[2] - sim.z_target) / min(axis[2], -1e-3))
        pts = []
        for j in range(sim.m):
            if j % 2 == 0:
                p = hit[:2] + rng.normal(0, 12, 2)
            else:
                ang, r = rng.uniform(0, 2 * np.pi), rng.uniform(5, cfg.max_range)
                p = cam[:2] + r * np.array([math.cos(ang), math.sin(ang)])
            pts.append(np.clip(p, 1, cfg.arena_size - 1))
        pts = np.array(pts)
        near = np.hypot(*(pts - cam[:2]).T) <= cfg.max_range
        sim.data.mocap_pos[sim.mocap_ids, :2] = pts
        import mujoco
        mujoco.mj_forward(sim.model, sim.data)
        obs = sim.observe()
        pixels = segmentation_pixels(renderer, sim.data, int(sim.cam_ids[i]), sim.target_geom_ids)
        for j in range(sim.m):
            if not near[j]:
                continue
            yaw, pitch, dist = obs.yaw[i, j], obs.pitch[i, j], obs.dist[i, j]
            # angular half-size of the body: skip targets that straddle the image border
            margin = math.atan2(cfg.target_height / 2 + cfg.target_radius, dist) + 1e-3
            straddle = abs(abs(yaw) - hx) < margin or abs(abs(pitch) - hy) < margin
            if straddle:
                continue
            if obs.covered[i, j]:
                assert pixels[j] > 0, (trial, j, np.degrees([yaw, pitch]))
                checked_in += 1
            elif abs(yaw) < np.pi / 2:  # in front of the camera but outside the frustum
                assert pixels[j] == 0, (trial, j, np.degrees([yaw, pitch]))
                checked_out += 1
    assert checked_in >= 10 and checked_out >= 5, (checked_in, checked_out)
