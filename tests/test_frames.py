"""The video's frames: the overview fills its picture with the arena; every target has a marker
of at least 8 px with its ID in the coverage colour in every view; the assignment is drawn as
white dashes with a legend, apart from the frustums' colours. Small renders (320 x 168)."""

import mujoco
import numpy as np
import pytest

from amot_mj.config import load_config
from amot_mj.drawing import marks
from amot_mj.drawing.frames import CAM_RGB, COUNT_RGBA, FrameRenderer
from amot_mj.sim import Simulation


@pytest.fixture(scope="module")
def scene():
    cfg = load_config("n4m5", render_width=320, render_height=168)
    sim = Simulation(cfg)
    sim.reset(np.random.default_rng(3))
    fr = FrameRenderer.for_sim(sim)
    yield sim, fr
    fr.close()


def _near(img, rgb01, tol=40):
    return (np.abs(img.astype(int) - np.round(255 * np.asarray(rgb01[:3]))).max(axis=-1) < tol)


def _blobs(mask):
    """Bounding-box sides (w, h) of the 8-connected blobs of ``mask``."""
    import cv2

    n, _, stats, _ = cv2.connectedComponentsWithStats(mask.astype(np.uint8), connectivity=8)
    return [(stats[k, cv2.CC_STAT_WIDTH], stats[k, cv2.CC_STAT_HEIGHT]) for k in range(1, n)]


def test_the_overview_fills_its_picture_with_the_arena(scene):
    sim, fr = scene
    d = fr.data
    d.qpos[:] = sim.data.qpos
    mujoco.mj_forward(fr.model, d)
    fr.over.enable_segmentation_rendering()
    try:
        fr.over.update_scene(d, camera=fr.over_cam, scene_option=fr.opt)
        seg = fr.over.render()
    finally:
        fr.over.disable_segmentation_rendering()
    floor = (seg[..., 0] == fr.model.geom("floor").id) & (seg[..., 1] == mujoco.mjtObj.mjOBJ_GEOM)
    ys, xs = np.nonzero(floor)
    assert floor.mean() > 0.5, floor.mean()  # the arena's own XML camera: 0.16
    assert np.ptp(xs) > 0.8 * seg.shape[1] and np.ptp(ys) > 0.9 * seg.shape[0]
    assert (seg[..., 0] < 0).mean() < 0.35  # sky: about 0.83 before


@pytest.mark.parametrize("count", [0, 2])
def test_every_target_has_a_marker_of_8_px_in_every_view(scene, count):
    sim, fr = scene
    covered = np.zeros((sim.n, sim.m), bool) if count == 0 else np.ones((sim.n, sim.m), bool)
    img = fr.frame(sim.data.qpos, sim.data.mocap_pos, covered)
    colour = COUNT_RGBA[count]
    tw, th = fr.tw, fr.th
    over = img[:, :2 * tw]
    big = [b for b in _blobs(_near(over[:-24], colour)) if min(b) >= 8]  # above the legend
    assert len(big) >= sim.m - 1, big  # one each (two may touch)
    seen = 0
    for i, cam in enumerate(fr.cams):
        r, c = i % 2, i // 2
        tile = img[r * th:(r + 1) * th, 2 * tw + c * tw:2 * tw + (c + 1) * tw]
        fr.view.update_scene(fr.data, camera=cam, scene_option=fr.opt)
        uv, front = marks.project(fr.view.scene, fr.data.mocap_pos[fr.mocap], tw, th)
        inside = front & (uv[:, 0] >= 8) & (uv[:, 0] < tw - 8) & (uv[:, 1] >= 24) & (uv[:, 1] < th - 8)
        blobs = _blobs(_near(tile, colour))
        assert sum(min(b) >= 8 for b in blobs) >= min(inside.sum(), 1), (i, blobs)
        for u, v in uv[inside].astype(int):  # the marker sits on the target's pixel
            patch = _near(tile[v - 7:v + 8, u - 7:u + 8], colour)
            assert patch.any(axis=0).sum() >= 8 and patch.any(axis=1).sum() >= 8, (i, u, v)
        seen += int(inside.sum())
    assert seen >= 4  # the check ran on targets in view


def test_assignment_lines_are_white_dashes_with_a_legend(scene):
    sim, fr = scene
    covered = np.ones((sim.n, sim.m), bool)
    assignment = np.zeros((sim.n, sim.m), bool)
    assignment[np.arange(sim.n), np.arange(sim.n) % sim.m] = True
    with_lines = fr.frame(sim.data.qpos, sim.data.mocap_pos, covered, assignment)
    without = fr.frame(sim.data.qpos, sim.data.mocap_pos, covered, None)
    ow = 2 * fr.tw
    white = lambda im: _near(im[:, :ow], (1, 1, 1), tol=25)  # noqa: E731
    assert white(with_lines).sum() > white(without).sum() + 100  # the dashes
    # the legend names the dashes where there is an assignment, in rows that fit the width
    for width in (320, 640):
        keys = []
        for assigned in (False, True):
            img = np.zeros((168, width, 3), np.uint8)
            marks.legend(img, COUNT_RGBA, assigned, CAM_RGB[0])
            keys.append(img)
            assert not img[:100].any()  # along the bottom only
            assert all(_near(img, c).any() for c in COUNT_RGBA)  # the coverage colours
            assert _near(img, CAM_RGB[0]).any()  # a frustum edge
        dashes = _near(keys[1], (1, 1, 1), tol=25) & ~_near(keys[0], (1, 1, 1), tol=25)
        assert dashes.sum() > 40, width  # the dashed sample and its words
        assert not keys[1][:, -3:].any()  # nothing runs off the right edge
    # no frustum colour is white, so a line of the assignment is not a frustum edge
    assert all(min(c) < 0.8 for c in CAM_RGB)
    # a dash pattern: along a line the white comes and goes
    a, b = np.array([10.0, 10.0]), np.array([150.0, 10.0])
    img = np.zeros((40, 200, 3), np.uint8)
    marks.dashed(img, a, b)
    row = _near(img[10, 10:150], (1, 1, 1), tol=25)
    assert 0.4 < row.mean() < 0.9 and np.count_nonzero(np.diff(row.astype(int)) == 1) >= 8


def test_a_line_to_a_camera_far_outside_the_picture_is_clipped():
    img = np.zeros((50, 100, 3), np.uint8)
    marks.dashed(img, (50.0, 25.0), (1e9, -1e9))  # returns at once, and draws toward it
    assert img.any()
    assert marks.clip_segment(np.array([-5.0, -5.0]), np.array([-1.0, -9.0]), 100, 50) is None
