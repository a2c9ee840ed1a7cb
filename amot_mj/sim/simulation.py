"""The simulation: a compiled arena, servo setpoints on the action grid, moving targets.

It holds one arena's MuJoCo model and data and runs the arithmetic of `amot_mj.sim.core` (the
setpoint grid, the target walk, the sensing) as its one-copy case; environments wrap it, and
`amot_mj.sim.batch.SimBatch` runs the same functions over E copies through the public methods
below. Names are looked up once at construction. All randomness comes from the generator passed
to `reset`.
"""

from __future__ import annotations

import math

import mujoco
import numpy as np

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
from amot_mj.sim.core import (
    Observation,
    clip_setpoints,
    coverage,
    observe_state,
    redraw_waypoints,
    walk_targets,
)

__all__ = ["N_ACTIONS", "Observation", "Simulation", "coverage", "decode_actions",
           "encode_actions", "line_of_sight", "observe_state"]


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
        self.grid_lo = np.array([self.pan_lim[0], self.tilt_lim[0]])  # (pan, tilt) limits
        self.grid_hi = np.array([self.pan_lim[1], self.tilt_lim[1]])
        pan_dir, tilt_dir = decode_actions(np.arange(N_ACTIONS))
        self.action_steps = np.stack([pan_dir, tilt_dir], axis=-1)  # action -> (pan, tilt) step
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
        """(n, 3) world positions of the rig cameras in metres (a copy)."""
        return self._cam_xpos[self.cam_ids]

    @property
    def cam_xmat(self) -> np.ndarray:
        """(n, 9) row-major orientations of the rig cameras, as MuJoCo's ``cam_xmat`` (a copy)."""
        return self._cam_xmat[self.cam_ids]

    @property
    def target_pos(self) -> np.ndarray:
        """(m, 3) target positions in metres (the mocap bodies)."""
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

    @property
    def episode_over(self) -> bool:
        """``episode_steps`` control steps have run since the last reset."""
        return self.t >= self.cfg.episode_steps

    def step(self, actions: np.ndarray) -> np.ndarray:
        """Apply one action per camera (ints in 0..8, validated by the caller), move the targets,
        run the substeps. Returns the number of axes whose setpoint moved, per camera (0, 1, 2)."""
        # (set_setpoints, set_target_xy and check_stable, written out: this is the hot path)
        new, moved = clip_setpoints(self.grid_idx, self.action_steps[actions], self.grid_lo,
                                    self.grid_hi)
        self.grid_idx = new
        self._ctrl[self._ctrl_idx] = new.ravel() * self.step_rad
        xy, arrived = walk_targets(self._mocap_pos[self.mocap_ids, :2], self.waypoints,
                                   self.cfg.target_speed)
        self._mocap_pos[self.mocap_ids, :2] = xy
        if arrived.any():
            redraw_waypoints((self.waypoints,), arrived[None], self.draw_waypoints)
        mujoco.mj_step(self.model, self.data, nstep=self.cfg.substeps)
        if self._warnings.any():
            self._raise_unstable()
        # mj_step leaves positions one substep stale; bring cameras to the final qpos.
        mujoco.mj_kinematics(self.model, self.data)
        mujoco.mj_camlight(self.model, self.data)
        self.t += 1
        return moved

    # ---- the pieces of a step, for SimBatch (E copies of the same core) ----
    def set_setpoints(self, grid: np.ndarray, ctrl: np.ndarray) -> None:
        """Grid setpoints (n, 2) and the servo targets they give, ``ctrl`` (2 n,) radians in
        (pan, tilt) order per camera: ``grid.ravel() * step_rad``."""
        self.grid_idx = grid
        self._ctrl[self._ctrl_idx] = ctrl

    def set_target_xy(self, xy: np.ndarray) -> None:
        """Move the targets to ground positions ``xy`` (m, 2) (their height stays)."""
        self._mocap_pos[self.mocap_ids, :2] = xy

    def draw_waypoints(self, copy: int, k: int) -> np.ndarray:
        """The next ``k`` waypoints (k, 2) from this simulation's generator (``copy``: its
        index in a `redraw_waypoints` call, unused)."""
        lo, hi = self.cfg.waypoint_margin, self.cfg.arena_size - self.cfg.waypoint_margin
        return self._rng.uniform(lo, hi, size=(k, 2))

    @property
    def warning_counts(self) -> np.ndarray:
        """MuJoCo's warning counters (a live view): any non-zero entry means instability."""
        return self._warnings

    def check_stable(self) -> None:
        """PhysicsError (naming the warnings and the fix) if MuJoCo warned during the step."""
        if self._warnings.any():
            self._raise_unstable()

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
        """The `Observation` of the current state: angles, distances, coverage, triangulation angles
        and metrics (with line of sight where there are occluders)."""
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
