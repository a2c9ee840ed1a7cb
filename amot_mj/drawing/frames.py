"""Tiled, labelled frames of a rollout: an overview of the arena beside every camera's view.

The overview shows the camera frustums (to their ground footprint), the coordinator's
assignment (lines camera -> target) where there is one, targets coloured by how many cameras
cover them (red 0, amber 1, green 2+), and the step and VDM2C in a corner. The renderer owns a
private copy of the model, so it never touches an environment's model or data.
"""

from __future__ import annotations

import math
import time

import cv2
import mujoco
import numpy as np

from amot_mj.config import Config
from amot_mj.drawing.offscreen import coarse_planes, make_renderer, scene_option

COUNT_RGBA = np.array([[0.90, 0.20, 0.20, 1.0],   # covered by 0 cameras
                       [1.00, 0.70, 0.10, 1.0],   # 1 camera
                       [0.20, 0.85, 0.30, 1.0]])  # 2+ cameras: can be triangulated
CAM_RGB = [(0.3, 0.6, 1.0), (1.0, 0.4, 0.8), (0.5, 1.0, 1.0), (1.0, 1.0, 0.4), (0.7, 0.5, 1.0),
           (1.0, 0.6, 0.3), (0.6, 1.0, 0.5), (0.9, 0.9, 0.9)]


def _add_geom(scene, kind, size, pos, mat, rgba):
    if scene.ngeom >= scene.maxgeom:
        return None
    g = scene.geoms[scene.ngeom]
    mujoco.mjv_initGeom(g, kind, np.asarray(size, float), np.asarray(pos, float),
                        np.asarray(mat, float).ravel(), np.asarray(rgba, np.float32))
    scene.ngeom += 1
    return g


def add_line(scene, a, b, rgba, width: float = 2.0) -> None:
    """Append a line segment from ``a`` to ``b`` (world coordinates, metres) of colour ``rgba`` and
    width ``width`` (pixels) to the MuJoCo ``scene``; nothing when the scene is full."""
    g = _add_geom(scene, mujoco.mjtGeom.mjGEOM_LINE, np.zeros(3), np.zeros(3), np.eye(3), rgba)
    if g is not None:
        mujoco.mjv_connector(g, mujoco.mjtGeom.mjGEOM_LINE, width, np.asarray(a, float),
                             np.asarray(b, float))


class FrameRenderer:
    """Renders frames from (qpos, mocap_pos, coverage, assignment) of a model given as XML."""

    def __init__(self, xml: str, cfg: Config, camera_names, target_names):
        self.cfg = cfg
        self.model = mujoco.MjModel.from_xml_string(xml)
        coarse_planes(self.model)  # before the renderers: their contexts bake the plane grids
        self.data = mujoco.MjData(self.model)
        self.cams = [self.model.camera(c).id for c in camera_names]
        self.camera_names = list(camera_names)
        self.target_geoms = [self.model.geom(t).id for t in target_names]
        self.mocap = [self.model.body(t).mocapid[0] for t in target_names]
        self.tw, self.th = cfg.render_width // 2, cfg.render_height // 2
        self.n = len(self.cams)
        self.cols = math.ceil(self.n / 2)
        self.view = make_renderer(self.model, self.th, self.tw)
        self.over = make_renderer(self.model, 2 * self.th, 2 * self.tw)
        self.opt = scene_option()
        self.view_seconds = 0.0
        self.views = 0

    @classmethod
    def for_sim(cls, sim) -> FrameRenderer:
        """A renderer for the cameras and targets of the `Simulation` ``sim`` (from its XML and
        config)."""
        from amot_mj.sim.arena import camera_name

        return cls(sim.xml, sim.cfg, [camera_name(i) for i in range(sim.n)],
                   [f"target{j}" for j in range(sim.m)])

    def sync_mounts(self, model: mujoco.MjModel) -> None:
        """Copy body placements from ``model`` (same XML) into the renderer's private copy, so
        mounts moved after compilation (`Simulation.set_mount`) are drawn where they are."""
        if model.nbody != self.model.nbody:
            raise ValueError(f"sync_mounts: the model has {model.nbody} bodies, the renderer's "
                             f"{self.model.nbody}; they come from different XML")
        self.model.body_pos[:] = model.body_pos
        self.model.body_quat[:] = model.body_quat

    @property
    def size(self) -> tuple[int, int]:
        """(width, height) of a frame."""
        return 2 * self.tw + self.cols * self.tw, 2 * self.th

    def close(self) -> None:
        """Release the view and overview renderers."""
        self.view.close()
        self.over.close()

    def frame(self, qpos, mocap_pos, covered, assignment=None, text: str = "") -> np.ndarray:
        """One tiled RGB frame (height, width, 3) uint8."""
        m, d = self.model, self.data
        d.qpos[:] = qpos
        d.mocap_pos[:] = mocap_pos
        mujoco.mj_forward(m, d)
        counts = np.minimum(np.asarray(covered).sum(axis=0), 2)
        m.geom_rgba[self.target_geoms] = COUNT_RGBA[counts]
        tiles = []
        t0 = time.perf_counter()
        for i, cam in enumerate(self.cams):
            self.view.update_scene(d, camera=cam, scene_option=self.opt)
            img = self.view.render().copy()
            label = f"{self.camera_names[i]}: " + (",".join(
                f"t{j}" for j in np.flatnonzero(covered[i])) or "-")
            _put(img, label, (6, 16), 0.45)
            tiles.append(img)
        self.view_seconds += time.perf_counter() - t0
        self.views += len(self.cams)
        over = self._overview(covered, assignment, counts)
        _put(over, text, (8, 22), 0.6)
        _legend(over)
        blank = np.zeros((self.th, self.tw, 3), np.uint8)
        tiles += [blank] * (2 * self.cols - self.n)
        grid = np.concatenate([np.concatenate(tiles[r::2][: self.cols], axis=1)
                               for r in range(2)], axis=0)
        return np.concatenate([over, grid], axis=1)

    def _overview(self, covered, assignment, counts) -> np.ndarray:
        d, cfg = self.data, self.cfg
        self.over.update_scene(d, camera="overview", scene_option=self.opt)
        scene = self.over.scene
        hx, hy = cfg.half_fov
        corners = np.array([[sx * math.tan(hx), sy * math.tan(hy), -1.0]
                            for sx, sy in ((-1, -1), (1, -1), (1, 1), (-1, 1))])
        for i, cam in enumerate(self.cams):
            rgba = (*CAM_RGB[i % len(CAM_RGB)], 0.9)
            pos, rot = d.cam_xpos[cam], d.cam_xmat[cam].reshape(3, 3)
            ends = []
            for c in corners:
                w = rot @ c
                s = (0.05 - pos[2]) / w[2] if w[2] < -1e-6 else np.inf
                ends.append(pos + w / np.linalg.norm(w) * min(s * np.linalg.norm(w), 1.5 * cfg.max_range))
            for e in ends:
                add_line(scene, pos, e, rgba, 1.5)
            for a, b in zip(ends, ends[1:] + ends[:1], strict=True):
                add_line(scene, a, b, rgba, 2.5)
            if assignment is not None:
                for j in np.flatnonzero(assignment[i]):
                    add_line(scene, pos, d.mocap_pos[self.mocap[j]], (*CAM_RGB[i % len(CAM_RGB)], 0.5), 4.0)
        for j, mid in enumerate(self.mocap):
            _add_geom(scene, mujoco.mjtGeom.mjGEOM_SPHERE, [1.6, 0, 0], d.mocap_pos[mid], np.eye(3),
                      COUNT_RGBA[counts[j]])
        return self.over.render().copy()


def _put(img, text, org, scale) -> None:
    if not text:
        return
    (w, h), base = cv2.getTextSize(text, cv2.FONT_HERSHEY_SIMPLEX, scale, 1)
    x, y = org
    cv2.rectangle(img, (x - 3, y - h - 3), (x + w + 3, y + base), (20, 20, 24), -1)
    cv2.putText(img, text, org, cv2.FONT_HERSHEY_SIMPLEX, scale, (255, 255, 255), 1, cv2.LINE_AA)


def _legend(img) -> None:
    h = img.shape[0]
    for k, name in enumerate(("0 cams", "1 cam", "2+ cams")):
        x = 8 + 90 * k
        color = tuple(int(255 * c) for c in COUNT_RGBA[k, :3])
        cv2.circle(img, (x + 6, h - 12), 6, color, -1, cv2.LINE_AA)
        _put(img, name, (x + 16, h - 7), 0.45)
