"""The World: E worlds of one arena, with the control step, the reset and the sensing written once.

A World holds every world's state as arrays with a leading world axis: the setpoint grid
``grid`` (E, n, 2), the waypoints (E, m, 2), the control step ``t`` (E,), each world's home tilt
(E, n) and its random generator. Physics sits behind a small interface (`HostPhysics`: one
``MjModel`` / ``MjData`` pair a world, stepped in a loop on the CPU); the World never touches
MuJoCo itself. A single simulation is a World of one (`amot_mj.sim.simulation.Simulation` is a
view of one row of a World), and `World.join` puts the simulations of many environments into one
World that steps and senses them together, with the very numbers each computes alone.

Every operation takes ``rows``, a slice of the worlds it acts on (all by default): a simulation
steps its own row, a vector environment all of them.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import mujoco
import numpy as np

from amot_mj.config import Config
from amot_mj.encoding import STAY
from amot_mj.errors import ConfigError, PhysicsError
from amot_mj.sim.arena import OCCLUDER_GROUP, home_pose
from amot_mj.sim.core import (
    Geometry,
    clip_setpoints,
    observe_state,
    redraw_waypoints,
    walk_targets,
)

__all__ = ["ALL", "HostPhysics", "World", "line_of_sight"]

ALL = slice(None)


def _as_slice(ids):
    """``ids`` as a slice where they are consecutive (a view instead of a copy), else as they
    are."""
    if isinstance(ids, slice):
        return ids
    ids = np.asarray(ids)
    if len(ids) and np.array_equal(ids, np.arange(ids[0], ids[0] + len(ids))):
        return slice(int(ids[0]), int(ids[0]) + len(ids))
    return ids


class HostPhysics:
    """The physics of E worlds on the CPU: one ``MjModel`` / ``MjData`` pair a world (a world's
    mounts live in its model), stepped one by one. ``index`` is the arena's name lookup
    (`amot_mj.sim.simulation.ArenaIndex`), shared by every world."""

    def __init__(self, index, models: Sequence, datas: Sequence):
        self.index, self.models, self.datas = index, list(models), list(datas)
        self.E = len(self.datas)
        cams, ctrl = _as_slice(index.cam_ids), _as_slice(index.ctrl_idx)
        tgt = index.mocap_ids
        # MjData's buffers never move: views (slices where the ids are consecutive, as in every
        # arena we build) of what every step reads and writes
        self._ctrl = [d.ctrl[ctrl] if isinstance(ctrl, slice) else d.ctrl for d in self.datas]
        self._ctrl_sel = slice(None) if isinstance(ctrl, slice) else ctrl
        self._xy = [d.mocap_pos[tgt, :2] for d in self.datas] if isinstance(tgt, slice) else None
        self._cams = cams
        self._warnings = [d.warning.number for d in self.datas]
        self._buffers: dict[int, tuple] = {}  # frame buffers by number of worlds read

    xp = np

    @staticmethod
    def array(a: np.ndarray) -> np.ndarray:
        """``a`` as this backend's array (the host's: itself)."""
        return a

    def worlds(self, rows: slice) -> range:
        """The world indices of ``rows``."""
        return range(self.E)[rows]

    def _buffer(self, count: int) -> tuple:
        buf = self._buffers.get(count)
        if buf is None:
            ix = self.index
            buf = self._buffers[count] = (np.empty((count, ix.n, 3)), np.empty((count, ix.n, 9)),
                                          np.empty((count, ix.m, 3)), np.empty((count, ix.m, 2)))
        return buf

    def frames(self, rows: slice = ALL):
        """(cam_xpos (E', n, 3), cam_xmat (E', n, 9), target_pos (E', m, 3)) of ``rows``, in
        buffers that the next call overwrites (copy what must outlive it)."""
        ix, worlds, cams = self.index, self.worlds(rows), self._cams
        xpos, xmat, pos, _ = self._buffer(len(worlds))
        for k, w in enumerate(worlds):
            d = self.datas[w]
            xpos[k] = d.cam_xpos[cams]
            xmat[k] = d.cam_xmat[cams]
            pos[k] = d.mocap_pos[ix.mocap_ids]
        return xpos, xmat, pos

    def target_xy(self, rows: slice = ALL) -> np.ndarray:
        """(E', m, 2) the targets' ground positions, in a buffer that the next call overwrites."""
        worlds = self.worlds(rows)
        out = self._buffer(len(worlds))[3]
        if self._xy is not None:
            for k, w in enumerate(worlds):
                out[k] = self._xy[w]
        else:
            for k, w in enumerate(worlds):
                out[k] = self.datas[w].mocap_pos[self.index.mocap_ids, :2]
        return out

    def set_target_xy(self, xy: np.ndarray, rows: slice = ALL) -> None:
        """Move the targets of ``rows`` to ground positions ``xy`` (E', m, 2)."""
        if self._xy is not None:
            for k, w in enumerate(self.worlds(rows)):
                self._xy[w][...] = xy[k]
            return
        for k, w in enumerate(self.worlds(rows)):
            self.datas[w].mocap_pos[self.index.mocap_ids, :2] = xy[k]

    def set_ctrl(self, ctrl: np.ndarray, rows: slice = ALL) -> None:
        """Servo targets ``ctrl`` (E', 2 n) radians, (pan, tilt) per camera."""
        sel = self._ctrl_sel
        for k, w in enumerate(self.worlds(rows)):
            self._ctrl[w][sel] = ctrl[k]

    def set_mount(self, w: int, i: int, pos, yaw: float) -> None:
        """Move rig i of world ``w`` to ``pos`` (x, y, z), its home direction to ``yaw`` (a
        model parameter: each world has its own model)."""
        b = self.index.mount_body_ids[i]
        self.models[w].body_pos[b] = pos
        self.models[w].body_quat[b] = (math.cos(yaw / 2), 0.0, 0.0, math.sin(yaw / 2))

    def place(self, worlds, setpoints: np.ndarray, xy: np.ndarray, z: float) -> None:
        """Reset ``worlds``: the model's rest state, joints and servos at ``setpoints`` (W, n, 2)
        radians, targets at ``xy`` (W, m, 2) and height ``z``, then their kinematics."""
        ix = self.index
        for k, w in enumerate(worlds):
            model, d = self.models[w], self.datas[w]
            mujoco.mj_resetData(model, d)
            d.qpos[ix.pan_qadr] = setpoints[k, :, 0]
            d.qpos[ix.tilt_qadr] = setpoints[k, :, 1]
            d.ctrl[ix.pan_act] = setpoints[k, :, 0]
            d.ctrl[ix.tilt_act] = setpoints[k, :, 1]
            d.mocap_pos[ix.mocap_ids, :2] = xy[k]
            d.mocap_pos[ix.mocap_ids, 2] = z
            mujoco.mj_forward(model, d)

    def step(self, substeps: int, rows: slice = ALL) -> list[int]:
        """``mj_step`` with the substeps in every world of ``rows``; returns the worlds where
        MuJoCo warned (their state is not to be trusted). The others get the kinematics of the
        final state (``mj_step`` leaves positions one substep stale)."""
        worlds, warn = self.worlds(rows), self._warnings
        for w in worlds:
            mujoco.mj_step(self.models[w], self.datas[w], nstep=substeps)
        # one check for all worlds (MuJoCo's warning counters stay 0 while it is stable)
        if (warn[worlds[0]] if len(worlds) == 1
                else np.concatenate([warn[w] for w in worlds])).any():
            return [w for w in worlds if warn[w].any()]
        for w in worlds:
            mujoco.mj_kinematics(self.models[w], self.datas[w])
            mujoco.mj_camlight(self.models[w], self.datas[w])
        return []

    def warnings(self, w: int) -> list[str]:
        """The names of MuJoCo's warnings raised in world ``w``."""
        return [mujoco.mjtWarning(i).name for i in np.flatnonzero(self._warnings[w])]

    def line_of_sight(self, rows: slice, cam_xpos, target_pos):
        """(E', n, m) bool line of sight (`line_of_sight` in each world), None without
        occluders."""
        if not len(self.index.occluder_geom_ids):
            return None
        return np.stack([line_of_sight(self.models[w], self.datas[w], cam_xpos[k], target_pos[k])
                         for k, w in enumerate(self.worlds(rows))])


class HostDraws:
    """Each world's random numbers from its own NumPy generator (``rngs[w]``, set at reset)."""

    def __init__(self, cfg: Config, E: int):
        self.lo, self.hi = cfg.waypoint_margin, cfg.arena_size - cfg.waypoint_margin
        self.rngs = [np.random.default_rng(0) for _ in range(E)]

    def points(self, worlds, k: int) -> np.ndarray:
        """(W, k, 2) uniform ground points inside the margin, each world from its generator."""
        return np.stack([self.rngs[w].uniform(self.lo, self.hi, size=(k, 2)) for w in worlds])

    def grid_pose(self, worlds, lo, hi, n: int) -> np.ndarray:
        """(W, n, 2) random grid setpoints: pan in lo[0]..hi[0], then tilt in lo[1]..hi[1]."""
        out = np.empty((len(worlds), n, 2), dtype=np.int64)
        for k, w in enumerate(worlds):
            out[k, :, 0] = self.rngs[w].integers(lo[0], hi[0] + 1, size=n)
            out[k, :, 1] = self.rngs[w].integers(lo[1], hi[1] + 1, size=n)
        return out

    def events(self, worlds, n: int, m: int, rates) -> tuple:
        """Each world's event steps, drawn after its reset's other draws: the control step at
        which each camera fails (W, n), each target leaves (W, m) and each free slot's target
        enters (W, m) (geometric with the per-step ``rates``; 0: never), then the entering
        targets' points and waypoints (W, m, 2)."""
        never = np.iinfo(np.int64).max
        out = [[] for _ in range(5)]
        for w in worlds:
            rng = self.rngs[w]
            for k, (rate, size) in enumerate(zip(rates, (n, m, m), strict=True)):
                out[k].append(rng.geometric(rate, size=size) if rate > 0
                              else np.full(size, never))
            out[3].append(rng.uniform(self.lo, self.hi, size=(m, 2)))
            out[4].append(rng.uniform(self.lo, self.hi, size=(m, 2)))
        return tuple(np.stack(x) for x in out)

    def redraw(self, waypoints: np.ndarray, arrived: np.ndarray, first: int) -> None:
        """Give every target that arrived its next waypoint, in place (`redraw_waypoints`);
        ``waypoints`` and ``arrived`` hold the worlds from ``first`` on."""
        rngs, lo, hi = self.rngs, self.lo, self.hi
        redraw_waypoints(waypoints, arrived,
                         lambda k, c: rngs[first + k].uniform(lo, hi, size=(c, 2)))


class World:
    """E worlds of one arena (see the module doc): ``reset(w, rng)``, ``step(actions)``,
    ``observe()``. Build one with `World.join` from simulations, or through `Simulation`."""

    def __init__(self, cfg: Config, index, physics, home_tilt, draws=None):
        self.cfg, self.index, self.physics = cfg, index, physics
        E, n, m = physics.E, index.n, index.m
        self.E, self.xp = E, physics.xp
        self.draws = HostDraws(cfg, E) if draws is None else draws
        arr = physics.array
        self.home_tilt = arr(np.array(home_tilt, dtype=np.int64).reshape(E, n))
        self.grid = arr(np.zeros((E, n, 2), dtype=np.int64))  # pan, tilt setpoints on the grid
        self.grid[:, :, 1] = self.home_tilt
        self.waypoints = arr(np.zeros((E, m, 2)))
        self.t = arr(np.zeros(E, dtype=np.int64))
        # who is there: cameras (E, n) that sense and move, targets (E, m) that walk and count
        self.cams = arr(np.ones((E, n), dtype=bool))
        self.targets = arr(np.ones((E, m), dtype=bool))
        # the layouts' own (a reset restores them after an episode's events)
        self.layout_cams, self.layout_targets = self.cams.copy(), self.targets.copy()
        self.events = cfg.events
        self.full = not self.events  # every camera and target present always: no masks applied
        if self.events:  # each world's event steps, drawn at reset (never: the largest int64)
            never = np.iinfo(np.int64).max
            self.fail_step = arr(np.full((E, n), never))
            self.leave_step = arr(np.full((E, m), never))
            self.enter_step = arr(np.full((E, m), never))
            self.enter_xy, self.enter_way = arr(np.zeros((E, m, 2))), arr(np.zeros((E, m, 2)))
        self._steps, self._lo, self._hi = (arr(np.asarray(a, dtype=np.int64)) for a in
                                           (index.action_steps, index.grid_lo, index.grid_hi))

    @classmethod
    def join(cls, sims: Sequence) -> World:
        """One World over the simulations ``sims`` (copies of one arena: same config, cameras
        and targets), each re-pointed to its row: stepping the World steps them all, and each
        stays usable alone."""
        if not sims:
            raise ValueError("World.join needs at least one simulation")
        first = sims[0]
        for s in sims:
            if s.cfg != first.cfg or s.n != first.n or s.m != first.m:
                raise ValueError("World.join's simulations must share one config, cameras and "
                                 "targets (copies of one arena)")
        physics = HostPhysics(first.index, [s.model for s in sims], [s.data for s in sims])
        world = cls(first.cfg, first.index, physics, np.stack([s.home_tilt for s in sims]))
        for k, s in enumerate(sims):
            world.grid[k], world.waypoints[k], world.t[k] = s.grid_idx, s.waypoints, s.t
            world.cams[k], world.targets[k] = s.cams_present, s.targets_present
            world.draws.rngs[k] = s.rng
            world.full &= s.world.full
            s.attach(world, k)
        return world

    # ---- layouts ----
    def set_mount(self, w: int, i: int, xy) -> None:
        """Mount camera i of world ``w`` at the boundary point ``xy``; its home pose follows."""
        yaw, tilt = home_pose(self.cfg, xy)
        self.physics.set_mount(w, i, (xy[0], xy[1], self.cfg.camera_height), yaw)
        self.home_tilt[w, i] = tilt

    def set_layout(self, w: int, layout) -> None:
        """World ``w`` takes ``layout`` (`amot_mj.layouts.Layout`): its first n cameras at the
        layout's mounts, its first m targets present, the rest parked and masked (every
        sensing, walk and metric then skips them). Takes effect at the next `reset`."""
        ix = self.index
        if not (1 <= layout.n <= ix.n and 1 <= layout.m <= ix.m
                and len(layout.mounts) == layout.n):
            raise ConfigError(f"layout n={layout.n}, m={layout.m} with {len(layout.mounts)} mounts "
                              f"does not fit this World of {ix.n} cameras and {ix.m} targets")
        for i, xy in enumerate(layout.mounts):
            self.set_mount(w, i, xy)
        self.layout_cams[w] = False
        self.layout_cams[w, :layout.n] = True
        self.layout_targets[w] = False
        self.layout_targets[w, :layout.m] = True
        self.cams[w], self.targets[w] = self.layout_cams[w], self.layout_targets[w]
        self.full = False

    def park(self) -> float:
        """Where absent targets wait, on both ground axes: one arena size outside the arena."""
        return -self.cfg.arena_size

    # ---- episodes ----
    def reset(self, worlds, init: str = "home", target_xy=None, rngs=None) -> None:
        """New episodes in ``worlds`` (indices): targets uniform in the arena (inside the
        margin) or at ``target_xy`` (W, m, 2), their first waypoints, cameras at home or a
        random grid pose (``init``). ``rngs``: the worlds' new generators (host draws)."""
        ix = self.index
        if init not in ("home", "random"):
            raise ValueError(f"init={init!r} is not 'home' or 'random'")
        if rngs is not None:
            for w, rng in zip(worlds, rngs, strict=True):
                self.draws.rngs[w] = rng
        if not self.full:  # the layout's cameras and targets, whatever the last episode's events
            self.cams[worlds], self.targets[worlds] = (self.layout_cams[worlds],
                                                       self.layout_targets[worlds])
        xy = self.draws.points(worlds, ix.m)
        if target_xy is not None:
            xy = target_xy
        self.waypoints[worlds] = self.draws.points(worlds, ix.m)
        if not self.full:  # absent targets wait outside the arena, at their waypoint
            absent = ~self.targets[worlds][..., None]
            xy = self.xp.where(absent, self.park(), xy)
            self.waypoints[worlds] = self.xp.where(absent, self.park(), self.waypoints[worlds])
        if init == "home":
            grid = self.xp.zeros_like(self.grid[worlds])
            grid[:, :, 1] = self.home_tilt[worlds]
        else:
            grid = self.draws.grid_pose(worlds, self._lo, self._hi, ix.n)
        self.grid[worlds] = grid
        self.physics.place(worlds, grid * ix.step_rad, xy, ix.z_target)
        self.t[worlds] = 0
        if self.events:
            cfg = self.cfg
            (self.fail_step[worlds], self.leave_step[worlds], self.enter_step[worlds],
             self.enter_xy[worlds], self.enter_way[worlds]) = self.draws.events(
                worlds, ix.n, ix.m, (cfg.camera_failure_rate, cfg.target_leave_rate,
                                     cfg.target_enter_rate))

    # ---- the control step ----
    def step(self, actions, rows: slice = ALL):
        """One control step of the worlds in ``rows``: ``actions`` (E', n) validated integers
        in 0..8 move each camera's setpoint one grid step per axis (clipped to the joint
        ranges), the targets walk (arrivals draw their next waypoints), the servos run
        ``cfg.substeps`` physics steps. Returns the number of axes whose setpoint moved, (E', n).
        Raises PhysicsError where MuJoCo warned."""
        ix, grid, xp = self.index, self.grid[rows], self.xp
        if not self.full:  # absent and failed cameras hold still
            actions = xp.where(self.cams[rows], actions, STAY)
        new, moved = clip_setpoints(grid, self._steps[actions], self._lo, self._hi, xp=xp)
        grid[...] = new
        self.physics.set_ctrl(new.reshape(len(new), -1) * ix.step_rad, rows)
        way = self.waypoints[rows]
        xy, arrived = walk_targets(self.physics.target_xy(rows), way, self.cfg.target_speed,
                                   xp=xp)
        self.physics.set_target_xy(xy, rows)
        if not self.full:  # absent targets stand at their waypoint: they never draw
            arrived = arrived & self.targets[rows]
        if arrived.any():
            self.draws.redraw(way, arrived, self.physics.worlds(rows)[0])
        unstable = self.physics.step(self.cfg.substeps, rows)
        if unstable:
            self._raise_unstable(unstable[0])
        self.t[rows] += 1
        if self.events:
            self._events(rows)
        return moved

    def _events(self, rows: slice) -> None:
        """The events of the step just run: cameras fail (they hold still and sense nothing),
        targets present at the reset leave (parked outside), free slots' targets enter (at their
        drawn point, toward their drawn waypoint). Each camera and target has one event at most."""
        t = self.t[rows][:, None]
        cams, targets, start = self.cams[rows], self.targets[rows], self.layout_targets[rows]
        cams &= self.fail_step[rows] != t
        leave = start & targets & (self.leave_step[rows] == t)
        enter = ~start & (self.enter_step[rows] == t)
        if not (leave.any() or enter.any()):
            return
        targets[leave], targets[enter] = False, True
        xy, way = self.physics.target_xy(rows), self.waypoints[rows]
        xy[leave], way[leave] = self.park(), self.park()
        xy[enter], way[enter] = self.enter_xy[rows][enter], self.enter_way[rows][enter]
        self.physics.set_target_xy(xy, rows)

    def _raise_unstable(self, w: int) -> None:
        cfg = self.cfg
        raise PhysicsError(
            f"MuJoCo reported {self.physics.warnings(w)} at control step {self.t[w] + 1}: the "
            f"simulation is unstable and MuJoCo reset its state. Settings: "
            f"timestep={cfg.timestep}, servo_kp={cfg.servo_kp}, substeps={cfg.substeps}. Fix: "
            "lower timestep or servo_kp (servo_kp * timestep^2 / 0.0433 must stay well below "
            "10), and reset().")

    # ---- sensing ----
    def observe(self, rows: slice = ALL) -> Geometry:
        """The `Geometry` of the worlds in ``rows``: (E', n, m) angles, distances and coverage,
        (E', n, n, m) triangulation angles and (E',) metrics (line of sight where there are
        occluders)."""
        xpos, xmat, pos = self.physics.frames(rows)
        visible = self.physics.line_of_sight(rows, xpos, pos)
        present = None if self.full else (self.cams[rows], self.targets[rows])
        return observe_state(self.cfg, xpos, xmat, pos, visible, present)

    def observe_world(self, w: int) -> Geometry:
        """World ``w``'s `Geometry` without the world axis, its metrics floats: what `observe`
        gives for it (the same sensing core on the same values), with less overhead for one."""
        row = slice(w, w + 1)
        xpos, xmat, pos = self.physics.frames(row)
        visible = self.physics.line_of_sight(row, xpos, pos)
        present = None if self.full else (self.cams[w], self.targets[w])
        return observe_state(self.cfg, xpos[0], xmat[0], pos[0],
                             None if visible is None else visible[0], present)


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

