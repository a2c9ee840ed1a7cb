"""The host backend of a `amot_mj.sim.world.World`: its physics on the CPU (`HostPhysics`, one
``MjModel`` / ``MjData`` pair a world, stepped in a loop), each world's random draws from its
own NumPy generator (`HostDraws`) and the occluders' line of sight (`line_of_sight`)."""

from __future__ import annotations

import math
from collections.abc import Sequence

import mujoco
import numpy as np

from amot_mj.config import Config
from amot_mj.sim.arena import OCCLUDER_GROUP
from amot_mj.sim.core import redraw_waypoints

__all__ = ["ALL", "HostDraws", "HostPhysics", "line_of_sight"]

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
    mounts live in its model), stepped one by one.

    Args:
        index: The arena's name lookup (`amot_mj.sim.simulation.ArenaIndex`), shared by every
            world.
        models: One ``MjModel`` per world, copies of one arena (each world's own mounts).
        datas: One ``MjData`` per world, of its model; their number is the World's E.
    """

    def __init__(self, index, models: Sequence, datas: Sequence):
        self.index, self.models, self.datas = index, list(models), list(datas)
        self.E = len(self.datas)
        cams, ctrl = _as_slice(index.cam_ids), _as_slice(index.ctrl_idx)
        tgt = index.mocap_ids
        # MjData's buffers never move: views (slices where the ids are consecutive, as in every
        # arena we build) of what every step reads and writes
        # the servos' block of ctrl as (n, 2): (pan, tilt) per camera, as the setpoint grid
        self._ctrl = [d.ctrl[ctrl].reshape(index.n, 2) if isinstance(ctrl, slice) else d.ctrl
                      for d in self.datas]
        self._ctrl_sel = slice(None) if isinstance(ctrl, slice) else ctrl
        self._xy = [d.mocap_pos[tgt, :2] for d in self.datas] if isinstance(tgt, slice) else None
        self._cams = cams
        self.occluded = bool(len(index.occluder_geom_ids))  # the arena has occluders
        self._warnings = [d.warning.number for d in self.datas]
        self._buffers: dict[int, tuple] = {}  # frame buffers by number of worlds read
        # one world's own: (1, m, 2) target positions, and its frames, as views where they can be
        self._xy1 = None if self._xy is None else [x[None] for x in self._xy]
        self._frames1 = [(d.cam_xpos[cams], d.cam_xmat[cams], d.mocap_pos[tgt])
                         for d in self.datas] if isinstance(cams, slice) and \
            isinstance(tgt, slice) else None
        # what a step reads and writes, world by world
        self._recs = [(m, d, c, None if self._xy is None else self._xy[w], self._warnings[w])
                      for w, (m, d, c) in enumerate(zip(self.models, self.datas, self._ctrl,
                                                        strict=True))]

    xp = np

    @staticmethod
    def array(a: np.ndarray) -> np.ndarray:
        """``a`` as this backend's array (the host's: itself).

        Args:
            a: A NumPy array.

        Returns:
            ``a`` itself.
        """
        return a

    def worlds(self, rows: slice) -> range:
        """The world indices of ``rows``.

        Args:
            rows: A slice of the worlds.

        Returns:
            The indices it selects, as a range over 0..E-1.
        """
        return range(self.E)[rows]

    def _buffer(self, count: int) -> tuple:
        buf = self._buffers.get(count)
        if buf is None:
            ix = self.index
            buf = self._buffers[count] = (np.empty((count, ix.n, 3)), np.empty((count, ix.n, 9)),
                                          np.empty((count, ix.m, 3)), np.empty((count, ix.m, 2)))
        return buf

    def frames(self, rows: slice = ALL):
        """The camera frames and target positions of ``rows``.

        Args:
            rows: The worlds read (default: all).

        Returns:
            (cam_xpos (E', n, 3), cam_xmat (E', n, 9), target_pos (E', m, 3)), metres and
            row-major rotations, in buffers that the next call overwrites (copy what must
            outlive it).
        """
        ix, worlds, cams = self.index, self.worlds(rows), self._cams
        xpos, xmat, pos, _ = self._buffer(len(worlds))
        for k, w in enumerate(worlds):
            d = self.datas[w]
            xpos[k] = d.cam_xpos[cams]
            xmat[k] = d.cam_xmat[cams]
            pos[k] = d.mocap_pos[ix.mocap_ids]
        return xpos, xmat, pos

    def world_frames(self, w: int):
        """The camera frames and target positions of world ``w`` alone.

        Args:
            w: The world's index.

        Returns:
            (cam_xpos (n, 3), cam_xmat (n, 9), target_pos (m, 3)): views of its MjData where the
            ids are consecutive (read them before the next step).
        """
        if self._frames1 is not None:
            return self._frames1[w]
        d = self.datas[w]
        return d.cam_xpos[self._cams], d.cam_xmat[self._cams], d.mocap_pos[self.index.mocap_ids]

    def target_xy(self, rows: slice = ALL) -> np.ndarray:
        """The targets' ground positions.

        Args:
            rows: The worlds read (default: all).

        Returns:
            (E', m, 2) ground positions in metres, in a buffer that the next call overwrites
            (for one world, a view of its MjData).
        """
        worlds = self.worlds(rows)
        if len(worlds) == 1 and self._xy1 is not None:
            return self._xy1[worlds[0]]
        out = self._buffer(len(worlds))[3]
        if self._xy is not None:
            for k, w in enumerate(worlds):
                out[k] = self._xy[w]
        else:
            for k, w in enumerate(worlds):
                out[k] = self.datas[w].mocap_pos[self.index.mocap_ids, :2]
        return out

    def set_target_xy(self, xy: np.ndarray, rows: slice = ALL) -> None:
        """Move the targets of ``rows`` to new ground positions (their height stays).

        Args:
            xy: (E', m, 2) ground positions in metres, one row per world of ``rows``.
            rows: The worlds changed (default: all).
        """
        if self._xy is not None:
            for k, w in enumerate(self.worlds(rows)):
                self._xy[w][...] = xy[k]
            return
        for k, w in enumerate(self.worlds(rows)):
            self.datas[w].mocap_pos[self.index.mocap_ids, :2] = xy[k]

    def set_mount(self, w: int, i: int, pos, yaw: float) -> None:
        """Move rig i of world ``w`` and turn its home direction (a model parameter: each world
        has its own model).

        Args:
            w: The world's index.
            i: The camera's index.
            pos: The mount's (x, y, z) position in metres.
            yaw: The home direction, radians about world z.
        """
        b = self.index.mount_body_ids[i]
        self.models[w].body_pos[b] = pos
        self.models[w].body_quat[b] = (math.cos(yaw / 2), 0.0, 0.0, math.sin(yaw / 2))

    def place(self, worlds, setpoints: np.ndarray, xy: np.ndarray, z: float) -> None:
        """Reset ``worlds``: the model's rest state, joints and servos at the setpoints, the
        targets placed, then their kinematics (``mj_forward``).

        Args:
            worlds: The indices of the W worlds reset.
            setpoints: (W, n, 2) pan and tilt in radians, for the joints and their servos.
            xy: (W, m, 2) the targets' ground positions in metres.
            z: The targets' centre height in metres.
        """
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

    def step(self, substeps: int, rows: slice = ALL, grid=None, xy=None) -> list[int]:
        """One control step of the worlds in ``rows``: the servos toward the setpoints, the
        targets moved, then ``mj_step`` with the substeps, world by world. Where no world
        warned, each gets the kinematics of its final state (``mj_step`` leaves positions one
        substep stale).

        Args:
            substeps: Physics steps per control step.
            rows: The worlds stepped (default: all).
            grid: (E', n, 2) setpoints on the step grid (radians: ``grid x index.step_rad``);
                None: the servos keep theirs.
            xy: (E', m, 2) the targets' new ground positions in metres; None: they stay.

        Returns:
            The indices of the worlds where MuJoCo warned (their state is not to be trusted);
            empty when none did.
        """
        recs, sel, rad = self._recs[rows], self._ctrl_sel, self.index.step_rad
        for k, (model, data, c, p, _) in enumerate(recs):
            if grid is not None:
                if sel == ALL:  # the servos' block of ctrl: written in place
                    np.multiply(grid[k], rad, out=c)
                else:
                    c[sel] = grid[k].reshape(-1) * rad
            if xy is not None:
                if p is not None:
                    p[...] = xy[k]
                else:
                    data.mocap_pos[self.index.mocap_ids, :2] = xy[k]
            mujoco.mj_step(model, data, nstep=substeps)
        # one check for all worlds (MuJoCo's warning counters stay 0 while it is stable)
        if np.count_nonzero(recs[0][4] if len(recs) == 1
                            else np.concatenate([r[4] for r in recs])):
            return [w for w in self.worlds(rows) if self._warnings[w].any()]
        for model, data, *_ in recs:
            mujoco.mj_kinematics(model, data)
            mujoco.mj_camlight(model, data)
        return []

    def warnings(self, w: int) -> list[str]:
        """The names of MuJoCo's warnings raised in world ``w``.

        Args:
            w: The world's index.

        Returns:
            The ``mjtWarning`` names whose counters are not 0.
        """
        return [mujoco.mjtWarning(i).name for i in np.flatnonzero(self._warnings[w])]

    def line_of_sight(self, rows: slice, cam_xpos, target_pos):
        """Line of sight in each world of ``rows`` (`line_of_sight`).

        Args:
            rows: The worlds tested.
            cam_xpos: (E', n, 3) camera positions in metres.
            target_pos: (E', m, 3) target centres in metres.

        Returns:
            (E', n, m) bool, True where nothing occludes; None without occluders.
        """
        if not self.occluded:
            return None
        return np.stack([line_of_sight(self.models[w], self.datas[w], cam_xpos[k], target_pos[k])
                         for k, w in enumerate(self.worlds(rows))])


class HostDraws:
    """Each world's random numbers from its own NumPy generator (``rngs[w]``, set at reset).

    Args:
        cfg: The config: the arena size and ``waypoint_margin`` bound every point drawn.
        E: The number of worlds (each starts with ``default_rng(0)`` until a reset sets it).
    """

    def __init__(self, cfg: Config, E: int):
        self.lo, self.hi = cfg.waypoint_margin, cfg.arena_size - cfg.waypoint_margin
        self.rngs = [np.random.default_rng(0) for _ in range(E)]

    def points(self, worlds, k: int) -> np.ndarray:
        """Uniform ground points inside the margin, each world from its generator.

        Args:
            worlds: The indices of the W worlds that draw.
            k: Points per world.

        Returns:
            (W, k, 2) ground points in metres.
        """
        return np.stack([self.rngs[w].uniform(self.lo, self.hi, size=(k, 2)) for w in worlds])

    def grid_pose(self, worlds, lo, hi, n: int) -> np.ndarray:
        """Random grid setpoints: pan in lo[0]..hi[0], then tilt in lo[1]..hi[1].

        Args:
            worlds: The indices of the W worlds that draw.
            lo: (2,) the lowest (pan, tilt) grid index.
            hi: (2,) the highest (pan, tilt) grid index (inclusive).
            n: Cameras per world.

        Returns:
            (W, n, 2) int64 setpoints on the step grid.
        """
        out = np.empty((len(worlds), n, 2), dtype=np.int64)
        for k, w in enumerate(worlds):
            out[k, :, 0] = self.rngs[w].integers(lo[0], hi[0] + 1, size=n)
            out[k, :, 1] = self.rngs[w].integers(lo[1], hi[1] + 1, size=n)
        return out

    def events(self, worlds, n: int, m: int, rates) -> tuple:
        """Each world's event steps, drawn after its reset's other draws.

        Args:
            worlds: The indices of the W worlds that draw.
            n: Cameras per world.
            m: Targets per world.
            rates: The per-step probabilities (camera failure, target leave, target enter);
                each step is geometric with its rate, and a rate of 0 never happens.

        Returns:
            The control step at which each camera fails (W, n), each target leaves (W, m) and
            each free slot's target enters (W, m) (never: the largest int64), then the entering
            targets' points and waypoints (W, m, 2).
        """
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
        """Give every target that arrived its next waypoint, in place (`redraw_waypoints`).

        Args:
            waypoints: (E', m, 2) the waypoints of consecutive worlds, changed in place.
            arrived: (E', m) bool, the targets that reached their waypoint.
            first: The world index of the first row (row k draws from ``rngs[first + k]``).
        """
        rngs, lo, hi = self.rngs, self.lo, self.hi
        redraw_waypoints(waypoints, arrived,
                         lambda k, c: rngs[first + k].uniform(lo, hi, size=(c, 2)))


_OCCLUDER_RAYS = np.zeros(mujoco.mjNGROUP, dtype=np.uint8)
_OCCLUDER_RAYS[OCCLUDER_GROUP] = 1


def line_of_sight(model, data, cam_xpos, target_pos) -> np.ndarray:
    """(n, m) bool: the straight segment from each camera to each target centre meets no
    geom of the occluders' group (`mujoco.mj_multiRay` from every camera; rigs, targets and the
    floor are in other groups and never occlude).

    Args:
        model: The arena's ``MjModel``.
        data: Its ``MjData``, holding the current kinematics.
        cam_xpos: (n, 3) camera positions in metres.
        target_pos: (m, 3) target centres in metres.

    Returns:
        (n, m) bool, True where nothing occludes the segment.
    """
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

