"""Tiled, labelled frames of a rollout: an overview of the arena beside every camera's view.

The overview, framed to fill its picture with the arena (`amot_mj.drawing.marks.fit_overview`),
shows the camera frustums (to their ground footprint, in each camera's colour), the
coordinator's assignment (white dashed lines camera -> target) where there is one, and a legend
for both. In the overview and in every camera's view each target has a marker with its ID,
coloured by how many cameras cover it (red 0, amber 1, green 2+; in a camera's view a ring where
that camera does not cover it). The step and VDM2C are in a corner. The renderer owns a private
copy of the model, so it never touches an environment's model or data.
"""

from __future__ import annotations

import math
import time

import mujoco
import numpy as np

from amot_mj.config import Config
from amot_mj.drawing import marks
from amot_mj.drawing.offscreen import coarse_planes, make_renderer, scene_option

COUNT_RGBA = np.array([[0.90, 0.20, 0.20, 1.0],   # covered by 0 cameras
                       [1.00, 0.70, 0.10, 1.0],   # 1 camera
                       [0.20, 0.85, 0.30, 1.0]])  # 2+ cameras: can be triangulated
CAM_RGB = [(0.3, 0.6, 1.0), (1.0, 0.4, 0.8), (0.5, 1.0, 1.0), (1.0, 1.0, 0.4), (0.7, 0.5, 1.0),
           (1.0, 0.6, 0.3), (0.6, 1.0, 0.5), (0.75, 0.5, 0.25)]  # no white: the assignment's


def _add_geom(scene, kind, size, pos, mat, rgba):
    if scene.ngeom >= scene.maxgeom:
        return None
    g = scene.geoms[scene.ngeom]
    mujoco.mjv_initGeom(g, kind, np.asarray(size, float), np.asarray(pos, float),
                        np.asarray(mat, float).ravel(), np.asarray(rgba, np.float32))
    scene.ngeom += 1
    return g


def add_line(scene, a, b, rgba, width: float = 2.0) -> None:
    """Append a line segment to the MuJoCo ``scene``; nothing when the scene is full.

    Args:
        scene: The ``MjvScene`` drawn next (its ``ngeom`` grows by one).
        a: (3,) the segment's start, world coordinates in metres.
        b: (3,) its end, world coordinates in metres.
        rgba: The colour, four floats in 0..1.
        width: The line's width in pixels.
    """
    g = _add_geom(scene, mujoco.mjtGeom.mjGEOM_LINE, np.zeros(3), np.zeros(3), np.eye(3), rgba)
    if g is not None:
        mujoco.mjv_connector(g, mujoco.mjtGeom.mjGEOM_LINE, width, np.asarray(a, float),
                             np.asarray(b, float))


class FrameRenderer:
    """Renders frames from (qpos, mocap_pos, coverage, assignment) of a model given as XML.

    Args:
        xml: The arena's MJCF, compiled into the renderer's private model.
        cfg: The config: render size (each tile is half ``render_width`` x ``render_height``),
            arena size, field of view and ``max_range``.
        camera_names: The model's names of the cameras to tile, in order.
        target_names: The names of the target bodies (and their geoms), in order.
    """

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
        self.over_cam = self._fit_overview()
        self.labels = [f"t{j}" for j in range(len(self.mocap))]
        self.view_seconds = 0.0
        self.views = 0

    def _fit_overview(self) -> mujoco.MjvCamera:
        """The overview camera framing the arena and the cameras where they are mounted."""
        mujoco.mj_forward(self.model, self.data)
        feet = self.data.cam_xpos[self.cams].copy()
        feet[:, 2] = 0.0  # the mounts on the ground (see `marks.fit_overview`)
        return marks.fit_overview(self.cfg.arena_size, feet, 2 * self.tw, 2 * self.th,
                                  float(self.model.vis.global_.fovy))

    @classmethod
    def for_sim(cls, sim) -> FrameRenderer:
        """A renderer for the cameras and targets of a simulation (from its XML and config).

        Args:
            sim: The `amot_mj.sim.simulation.Simulation`.

        Returns:
            The renderer, for its n cameras and m targets.
        """
        from amot_mj.sim.arena import camera_name

        return cls(sim.xml, sim.cfg, [camera_name(i) for i in range(sim.n)],
                   [f"target{j}" for j in range(sim.m)])

    def sync_mounts(self, model: mujoco.MjModel) -> None:
        """Copy body placements from ``model`` into the renderer's private copy, so mounts moved
        after compilation (`Simulation.set_mount`) are drawn where they are.

        Args:
            model: A model compiled from the same XML (the overview is framed again where its
                bodies moved).

        Raises:
            ValueError: ``model`` has another number of bodies (it comes from different XML).
        """
        if model.nbody != self.model.nbody:
            raise ValueError(f"sync_mounts: the model has {model.nbody} bodies, the renderer's "
                             f"{self.model.nbody}; they come from different XML")
        if np.array_equal(self.model.body_pos, model.body_pos) and \
                np.array_equal(self.model.body_quat, model.body_quat):
            return
        self.model.body_pos[:] = model.body_pos
        self.model.body_quat[:] = model.body_quat
        self.over_cam = self._fit_overview()  # framed for the mounts where they are now

    @property
    def size(self) -> tuple[int, int]:
        """(width, height) of a frame."""
        return 2 * self.tw + self.cols * self.tw, 2 * self.th

    def close(self) -> None:
        """Release the view and overview renderers."""
        self.view.close()
        self.over.close()

    def frame(self, qpos, mocap_pos, covered, assignment=None, text: str = "",
              present=None) -> np.ndarray:
        """One tiled RGB frame: the overview beside every camera's view.

        Args:
            qpos: (nq,) the model's joint positions (radians for the hinges).
            mocap_pos: (nmocap, 3) the mocap bodies' positions in metres (the targets).
            covered: (n, m) bool, camera i covers target j (colours the markers).
            assignment: (n, m) bool, the coordinator's camera -> target assignment, drawn as
                dashed lines with its legend; None: none drawn.
            text: The caption in the overview's corner (videos write the step and VDM2C,
                `amot_mj.render.video.frame_text`).
            present: (n,) bool, the cameras there (a failed one's view is dimmed and labelled
                "failed"); None: every camera.

        Returns:
            (height, width, 3) uint8, where (width, height) is `size`.
        """
        m, d = self.model, self.data
        d.qpos[:] = qpos
        d.mocap_pos[:] = mocap_pos
        mujoco.mj_forward(m, d)
        counts = np.minimum(np.asarray(covered).sum(axis=0), 2)
        m.geom_rgba[self.target_geoms] = COUNT_RGBA[counts]
        tiles = []
        t0 = time.perf_counter()
        targets = d.mocap_pos[self.mocap]
        colours = COUNT_RGBA[counts]
        for i, cam in enumerate(self.cams):
            self.view.update_scene(d, camera=cam, scene_option=self.opt)
            img = self.view.render().copy()
            uv, front = marks.project(self.view.scene, targets, self.tw, self.th)
            marks.markers(img, uv, front, colours, self.labels, filled=covered[i])
            label = f"{self.camera_names[i]}: " + (",".join(
                f"t{j}" for j in np.flatnonzero(covered[i])) or "-")
            if present is not None and not present[i]:
                img //= 3
                label = f"{self.camera_names[i]}: failed"
            marks.text(img, label, (6, 16), 0.45)
            tiles.append(img)
        self.view_seconds += time.perf_counter() - t0
        self.views += len(self.cams)
        over = self._overview(assignment, colours)
        marks.text(over, text, (8, 22), 0.6)
        marks.legend(over, COUNT_RGBA, assignment is not None, CAM_RGB[0])
        blank = np.zeros((self.th, self.tw, 3), np.uint8)
        tiles += [blank] * (2 * self.cols - self.n)
        grid = np.concatenate([np.concatenate(tiles[r::2][: self.cols], axis=1)
                               for r in range(2)], axis=0)
        return np.concatenate([over, grid], axis=1)

    def _overview(self, assignment, colours) -> np.ndarray:
        d, cfg = self.data, self.cfg
        self.over.update_scene(d, camera=self.over_cam, scene_option=self.opt)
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
        img = self.over.render().copy()
        w, h = 2 * self.tw, 2 * self.th
        targets, _ = marks.project(scene, d.mocap_pos[self.mocap], w, h)
        cams, front = marks.project(scene, d.cam_xpos[self.cams], w, h)
        if assignment is not None:
            for i, j in zip(*np.nonzero(assignment), strict=True):
                marks.dashed(img, cams[i], targets[j])
        marks.camera_tags(img, cams, front, [f"cam{i}" for i in range(self.n)],
                          [CAM_RGB[i % len(CAM_RGB)] for i in range(self.n)])
        marks.markers(img, targets, np.ones(len(targets), bool), colours, self.labels)
        return img
