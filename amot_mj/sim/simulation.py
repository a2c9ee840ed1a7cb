"""The simulation: a compiled arena, servo setpoints on the action grid, moving targets.

It gathers MuJoCo state and calls `amot_mj.geometry`; environments wrap it. Names are looked up
once at construction. All randomness comes from the generator passed to `reset`.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import mujoco
import numpy as np

from amot_mj import geometry, metrics
from amot_mj.config import Config
from amot_mj.encoding import N_ACTIONS, decode_actions, encode_actions
from amot_mj.errors import PhysicsError
from amot_mj.sim.arena import (
    OCCLUDER_GROUP,
    build_arena,
    camera_name,
    home_pose,
    target_centre_height,
)

__all__ = ["N_ACTIONS", "Observation", "Simulation", "decode_actions", "encode_actions",
           "observe_state"]


@dataclass(frozen=True)
class Observation:
    """Geometry of one instant: relative angles (rad), distances, coverage and triangulation."""

    yaw: np.ndarray  # (n, m)
    pitch: np.ndarray  # (n, m)
    dist: np.ndarray  # (n, m) 3D distance
    covered: np.ndarray  # (n, m) bool
    tri: np.ndarray  # (n, n, m) triangulation angles
    metrics: dict  # vdm2c, m2c, coverage (floats)


class Simulation:
    """One arena: `reset(rng)`, `step(actions)`, `observe()`; exposes `model` and `data`."""

    def __init__(self, cfg: Config, mounts=None, n_targets: int | None = None):
        self.cfg = cfg
        self.mounts = tuple(cfg.mounts if mounts is None else mounts)
        self.n = len(self.mounts)
        self.m = cfg.n_targets if n_targets is None else n_targets
        self.mjcf_model = build_arena(cfg, self.mounts, self.m)
        self.xml = self.mjcf_model.to_xml_string()
        self.model = mujoco.MjModel.from_xml_string(self.xml)
        self.data = mujoco.MjData(self.model)
        m = self.model
        self.cam_ids = np.array([m.camera(camera_name(i)).id for i in range(self.n)])
        self.pan_qadr = np.array([m.joint(f"rig{i}/pan").qposadr[0] for i in range(self.n)])
        self.tilt_qadr = np.array([m.joint(f"rig{i}/tilt").qposadr[0] for i in range(self.n)])
        self.pan_act = np.array([m.actuator(f"rig{i}/pan").id for i in range(self.n)])
        self.tilt_act = np.array([m.actuator(f"rig{i}/tilt").id for i in range(self.n)])
        self.mocap_ids = np.array([m.body(f"target{j}").mocapid[0] for j in range(self.m)])
        # targets are the only mocap bodies, in order: a slice is a view, fancy indexing a copy
        if np.array_equal(self.mocap_ids, np.arange(self.m)) and m.nmocap == self.m:
            self.mocap_ids = slice(0, self.m)
        self.target_geom_ids = np.array([m.geom(f"target{j}").id for j in range(self.m)])
        self.mount_body_ids = np.array([m.body(f"rig{i}/").id for i in range(self.n)])
        step = cfg.step_deg
        self.pan_lim = tuple(round(v / step) for v in cfg.pan_range_deg)
        self.tilt_lim = tuple(round(v / step) for v in cfg.tilt_range_deg)
        self.step_rad = math.radians(step)
        self.half_fov = cfg.half_fov
        self.z_target = target_centre_height(cfg)
        self.home_tilt = np.array([home_pose(cfg, xy)[1] for xy in self.mounts])
        # grid setpoints, (n, 2): pan and tilt indices (radians = index * step_rad)
        self.grid_idx = np.stack([np.zeros(self.n, dtype=np.int64), self.home_tilt], axis=-1)
        self._lo = np.array([self.pan_lim[0], self.tilt_lim[0]])
        self._hi = np.array([self.pan_lim[1], self.tilt_lim[1]])
        pan_dir, tilt_dir = decode_actions(np.arange(N_ACTIONS))
        self._delta = np.stack([pan_dir, tilt_dir], axis=-1)  # action -> (pan, tilt) step
        self._ctrl_idx = np.stack([self.pan_act, self.tilt_act], axis=-1).ravel()
        self.waypoints = np.zeros((self.m, 2))
        self.t = 0
        self._rng = np.random.default_rng(0)
        self._warnings = self.data.warning.number  # a live view of MuJoCo's warning counters
        # MjData's buffers never move: keep views of what every step touches
        self._ctrl = self.data.ctrl
        self._mocap_pos = self.data.mocap_pos
        self._cam_xpos = self.data.cam_xpos
        self._cam_xmat = self.data.cam_xmat
        self._scratch = None  # MjData for pose_frame, made on first use
        self.occluder_geom_ids = np.array([m.geom(f"occluder{k}").id
                                           for k in range(len(cfg.occluders))], dtype=np.int64)

    @property
    def pan_idx(self) -> np.ndarray:
        """(n,) pan setpoints as indices on the step grid (a view)."""
        return self.grid_idx[:, 0]

    @pan_idx.setter
    def pan_idx(self, value) -> None:
        self.grid_idx[:, 0] = value

    @property
    def tilt_idx(self) -> np.ndarray:
        """(n,) tilt setpoints as indices on the step grid (a view)."""
        return self.grid_idx[:, 1]

    @tilt_idx.setter
    def tilt_idx(self, value) -> None:
        self.grid_idx[:, 1] = value

    # ---- state ----
    @property
    def cam_xpos(self) -> np.ndarray:
        return self._cam_xpos[self.cam_ids]

    @property
    def cam_xmat(self) -> np.ndarray:
        return self._cam_xmat[self.cam_ids]

    @property
    def target_pos(self) -> np.ndarray:
        return self._mocap_pos[self.mocap_ids]

    @property
    def joint_angles(self) -> np.ndarray:
        """(n, 2) pan and tilt joint angles in radians."""
        q = self.data.qpos
        return np.stack([q[self.pan_qadr], q[self.tilt_qadr]], axis=-1)

    @property
    def setpoints(self) -> np.ndarray:
        """(n, 2) pan and tilt servo setpoints in radians (on the step grid)."""
        return np.stack([self.pan_idx, self.tilt_idx], axis=-1) * self.step_rad

    # ---- episode ----
    def set_mount(self, i: int, xy) -> None:
        """Move rig i to a new boundary mount (its home yaw follows). Model parameter change."""
        x, y = xy
        yaw, tilt = home_pose(self.cfg, (x, y))
        b = self.mount_body_ids[i]
        self.model.body_pos[b] = (x, y, self.cfg.camera_height)
        self.model.body_quat[b] = (math.cos(yaw / 2), 0.0, 0.0, math.sin(yaw / 2))
        self.home_tilt[i] = tilt
        mounts = list(self.mounts)
        mounts[i] = (float(x), float(y))
        self.mounts = tuple(mounts)

    def reset(self, rng: np.random.Generator, init: str = "home", target_xy=None) -> None:
        """Targets uniform in the arena (inside the margin) or at ``target_xy`` (m, 2), cameras at
        home or a random grid pose."""
        self._rng = rng
        cfg = self.cfg
        mujoco.mj_resetData(self.model, self.data)
        lo, hi = cfg.waypoint_margin, cfg.arena_size - cfg.waypoint_margin
        xy = rng.uniform(lo, hi, size=(self.m, 2))
        if target_xy is not None:
            xy = np.asarray(target_xy, dtype=np.float64).reshape(self.m, 2)
        self.waypoints = rng.uniform(lo, hi, size=(self.m, 2))
        if init == "home":
            self.pan_idx = np.zeros(self.n, dtype=np.int64)
            self.tilt_idx = self.home_tilt.copy()
        elif init == "random":
            self.pan_idx = rng.integers(self.pan_lim[0], self.pan_lim[1] + 1, size=self.n)
            self.tilt_idx = rng.integers(self.tilt_lim[0], self.tilt_lim[1] + 1, size=self.n)
        else:
            raise ValueError(f"init={init!r} is not 'home' or 'random'")
        sp = self.setpoints
        self.data.qpos[self.pan_qadr] = sp[:, 0]
        self.data.qpos[self.tilt_qadr] = sp[:, 1]
        self.data.ctrl[self.pan_act] = sp[:, 0]
        self.data.ctrl[self.tilt_act] = sp[:, 1]
        self.data.mocap_pos[self.mocap_ids, :2] = xy
        self.data.mocap_pos[self.mocap_ids, 2] = self.z_target
        self.t = 0
        mujoco.mj_forward(self.model, self.data)

    def step(self, actions: np.ndarray) -> np.ndarray:
        """Apply one action per camera (ints in 0..8, validated by the caller), move the targets,
        run the substeps. Returns the number of axes whose setpoint moved, per camera (0, 1, 2)."""
        new = np.minimum(np.maximum(self.grid_idx + self._delta[actions], self._lo), self._hi)
        moved = (new != self.grid_idx).sum(axis=1)
        self.grid_idx = new
        self._ctrl[self._ctrl_idx] = new.ravel() * self.step_rad
        self._move_targets()
        mujoco.mj_step(self.model, self.data, nstep=self.cfg.substeps)
        if self._warnings.any():
            self._raise_unstable()
        # mj_step leaves positions one substep stale; bring cameras to the final qpos.
        mujoco.mj_kinematics(self.model, self.data)
        mujoco.mj_camlight(self.model, self.data)
        self.t += 1
        return moved

    def pose_frame(self, i: int, pan_idx: int, tilt_idx: int, data=None):
        """(cam_xpos, cam_xmat) of camera i at a grid pose, computed in a scratch MjData."""
        if data is None:
            if self._scratch is None:
                self._scratch = mujoco.MjData(self.model)
            data = self._scratch
        data.qpos[self.pan_qadr[i]] = pan_idx * self.step_rad
        data.qpos[self.tilt_qadr[i]] = tilt_idx * self.step_rad
        mujoco.mj_kinematics(self.model, data)
        mujoco.mj_camlight(self.model, data)
        c = self.cam_ids[i]
        return data.cam_xpos[c:c + 1].copy(), data.cam_xmat[c:c + 1].copy()

    def _raise_unstable(self) -> None:
        names = [mujoco.mjtWarning(i).name for i in np.flatnonzero(self._warnings)]
        cfg = self.cfg
        raise PhysicsError(
            f"MuJoCo reported {names} at control step {self.t + 1}: the simulation is unstable "
            f"and MuJoCo reset its state. Settings: timestep={cfg.timestep}, "
            f"servo_kp={cfg.servo_kp}, substeps={cfg.substeps}. Fix: lower timestep or "
            "servo_kp (servo_kp * timestep^2 / 0.0433 must stay well below 10), and reset().")

    def _move_targets(self) -> None:
        """Each target walks target_speed toward its waypoint; on arrival it stops there and
        draws the next waypoint (only then, so the generator's stream follows the walk)."""
        pos = self._mocap_pos[self.mocap_ids, :2]
        delta = self.waypoints - pos
        dist = np.sqrt(np.einsum("ij,ij->i", delta, delta))
        speed = self.cfg.target_speed
        arrived = dist <= speed
        if arrived.any():
            step = delta * (speed / np.maximum(dist, 1e-12))[:, None]
            self._mocap_pos[self.mocap_ids, :2] = np.where(arrived[:, None], self.waypoints,
                                                           pos + step)
            lo, hi = self.cfg.waypoint_margin, self.cfg.arena_size - self.cfg.waypoint_margin
            self.waypoints[arrived] = self._rng.uniform(lo, hi, size=(int(arrived.sum()), 2))
        else:
            self._mocap_pos[self.mocap_ids, :2] = pos + delta * (speed / dist)[:, None]

    def line_of_sight(self, target_pos: np.ndarray | None = None,
                      cam_xpos: np.ndarray | None = None) -> np.ndarray | None:
        """(n, m) bool: the segment from camera i to target j's centre meets no occluder; None
        without occluders (everything visible). See `line_of_sight`."""
        if not len(self.occluder_geom_ids):
            return None
        pos = self.target_pos if target_pos is None else target_pos
        return line_of_sight(self.model, self.data, self.cam_xpos if cam_xpos is None else cam_xpos,
                             pos)

    def observe(self) -> Observation:
        return observe_state(self.cfg, self.cam_xpos, self.cam_xmat, self.target_pos,
                             self.line_of_sight())


_OCCLUDER_RAYS = np.zeros(mujoco.mjNGROUP, dtype=np.uint8)
_OCCLUDER_RAYS[OCCLUDER_GROUP] = 1


def line_of_sight(model, data, cam_xpos, target_pos) -> np.ndarray:
    """(n, m) bool: the straight segment from each camera to each target centre meets no
    geom of the occluders' group (`mujoco.mj_multiRay` from every camera; rigs, targets and the
    floor are in other groups and never occlude). ``data`` must hold the current kinematics."""
    cams = np.asarray(cam_xpos, dtype=np.float64).reshape(-1, 3)
    pos = np.asarray(target_pos, dtype=np.float64).reshape(-1, 3)
    m = len(pos)
    ids, dist = np.zeros(m, dtype=np.int32), np.zeros(m, dtype=np.float64)
    out = np.empty((len(cams), m), dtype=bool)
    for i, c in enumerate(cams):
        vec = pos - c
        length = np.linalg.norm(vec, axis=-1)
        unit = np.ascontiguousarray(vec / length[:, None]).ravel()
        mujoco.mj_multiRay(model, data, np.ascontiguousarray(c), unit, _OCCLUDER_RAYS, 1, -1,
                           ids, dist, None, m, mujoco.mjMAXVAL)
        out[i] = (ids < 0) | (dist >= length)
    return out


def coverage(cfg: Config, cam_xpos, cam_xmat, target_pos, visible=None):
    """The one coverage rule: (yaw, pitch, dist, covered), each (..., n, m), batched over any
    leading dimensions. Camera i covers target j when |yaw| < hfov/2, |pitch| < vfov/2, the
    range (``range_metric``) is at most ``max_range`` and, given ``visible`` ((..., n, m) bool,
    `line_of_sight`), nothing occludes the line between them."""
    yaw, pitch, dist = geometry.relative_angles(cam_xpos, cam_xmat, target_pos)
    rng = geometry.viewing_range(cam_xpos, target_pos, cfg.range_metric)
    hx, hy = cfg.half_fov
    covered = geometry.coverage_matrix(yaw, pitch, rng, hx, hy, cfg.max_range)
    if visible is not None:
        covered &= visible
    return yaw, pitch, dist, covered


def observe_state(cfg: Config, cam_xpos, cam_xmat, target_pos, visible=None) -> Observation:
    """The sensing core: the geometry and every step metric of the registry
    (`amot_mj.metrics`) from MuJoCo's camera frames and the target positions, batched over any
    leading dimensions (metrics are floats for one instant, arrays for a batch).

    Every environment (through `Simulation.observe`), the vectorised MARL copies, the replay,
    ExecutorEnv's coverable sets and the Oracle (`coverage`, for every grid pose at once) sense
    through it. ``visible``: the visibility hook (`line_of_sight`; None: nothing occludes)."""
    yaw, pitch, dist, covered = coverage(cfg, cam_xpos, cam_xmat, target_pos, visible)
    tri = geometry.triangulation_angles(cam_xpos, target_pos)
    met = metrics.compute(covered, tri)
    if covered.ndim == 2:
        met = {k: float(v) for k, v in met.items()}
    return Observation(yaw, pitch, dist, covered, tri, met)
