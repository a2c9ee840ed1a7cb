"""The MuJoCo Warp backend: N copies of one arena's physics on a device, and their random draws.

This module supplies only what the host backend (`amot_mj.sim.host.HostPhysics` and
`HostDraws`) gets from MuJoCo and NumPy: the physics step (``mujoco_warp.step`` with the
substeps, then the kinematics and the camera frames), the state it reads and writes (joints,
servo targets, mocap targets, camera frames, as torch tensors sharing memory with Warp's arrays)
and each world's random numbers (`DeviceDraws`). The control step, the reset and the sensing
are `amot_mj.sim.world.World`'s, run over torch tensors.

Random draws: a counter-based hash (splitmix64) of (reset seed, world index, draw counter), so
world k of a batch draws the same numbers whatever the batch size, and the same seed gives the
same batch. They are not NumPy's streams.

Requires the optional extra ``[gpu]`` (``mujoco-warp``, ``warp-lang``); runs on ``device="cpu"``
(Warp's CPU backend) or ``"cuda"``.
"""

from __future__ import annotations

import numpy as np
import torch

from amot_mj.devices import (
    MAX_WORLDS,
    MEMORY_FACTOR,
    check_world_memory,
    free_memory,
    import_warp,
)
from amot_mj.sim.simulation import Simulation

__all__ = ["MAX_WORLDS", "MEMORY_FACTOR", "DeviceDraws", "WarpPhysics", "free_memory"]


# ---- the random draws: splitmix64 over (seed, world, counter) -----------------------------
_GOLDEN = -7046029254386353131  # 0x9E3779B97F4A7C15 as a signed 64-bit integer
_MIX1 = -4658895280553007687  # 0xBF58476D1CE4E5B9
_MIX2 = -7723592293110705685  # 0x94D049BB133111EB


def _shr(z: torch.Tensor, bits: int) -> torch.Tensor:
    """Logical right shift of int64 tensors (torch's >> is arithmetic)."""
    return (z >> bits) & ((1 << (64 - bits)) - 1)


def _mix(z: torch.Tensor) -> torch.Tensor:
    """splitmix64's step: add the golden gamma, then its finaliser (int64 wraps modulo 2^64)."""
    z = z + _GOLDEN
    z = (z ^ _shr(z, 30)) * _MIX1
    z = (z ^ _shr(z, 27)) * _MIX2
    return z ^ _shr(z, 31)


def splitmix_uniform(seed: int, world: torch.Tensor, index: torch.Tensor) -> torch.Tensor:
    """float64 uniforms in [0, 1): a counter-based stream per world, hash(hash(hash(seed) ^
    world) ^ index) with splitmix64's mixer."""
    s = _mix(torch.tensor(seed, dtype=torch.long, device=world.device))
    z = _mix(_mix(s ^ world) ^ index)
    return _shr(z, 11).to(torch.float64) / float(1 << 53)


class DeviceDraws:
    """Each world's random numbers from its device stream (`splitmix_uniform` over (seed,
    world, draw counter)): the random source of a `World` on `WarpPhysics`.

    Args:
        cfg: The config: the arena size and ``waypoint_margin`` bound every point drawn.
        num_worlds: N, the worlds (each with its own draw counter, from 0; the seed is 0 until
            `seed` sets it).
        device: The torch device of the counters and of every draw.
    """

    def __init__(self, cfg, num_worlds: int, device: torch.device):
        self.lo, self.hi = cfg.waypoint_margin, cfg.arena_size - cfg.waypoint_margin
        self.device, self._seed = device, 0
        self._draws = torch.zeros(num_worlds, dtype=torch.long, device=device)  # per world
        self._world = torch.arange(num_worlds, dtype=torch.long, device=device)

    def seed(self, seed: int) -> None:
        """Reseed every world's stream and zero its draw counter.

        Args:
            seed: The reset seed, taken modulo 2^63.
        """
        self._seed = seed % 2 ** 63
        self._draws.zero_()

    def uniform(self, worlds: torch.Tensor, *shape) -> torch.Tensor:
        """Uniforms in [0, 1), each world from its own stream (its counter advances by the
        number drawn).

        Args:
            worlds: (W,) int64 tensor on the device, the indices of the worlds that draw.
            *shape: The shape drawn per world; none: one number.

        Returns:
            (W, *shape) float32 tensor on the device.
        """
        k = int(np.prod(shape)) if shape else 1
        idx = self._draws[worlds, None] + torch.arange(k, device=self.device)
        self._draws[worlds] += k
        u = splitmix_uniform(self._seed, self._world[worlds, None], idx)
        return u.reshape(len(worlds), *shape).to(torch.float32)

    def points(self, worlds: torch.Tensor, k: int) -> torch.Tensor:
        """Uniform ground points inside the margin, each world from its own stream.

        Args:
            worlds: (W,) int64 tensor on the device, the indices of the worlds that draw.
            k: Points per world.

        Returns:
            (W, k, 2) float32 ground points in metres, at least ``waypoint_margin`` from the
                arena's sides.
        """
        return self.lo + (self.hi - self.lo) * self.uniform(worlds, k, 2)

    def grid_pose(self, worlds: torch.Tensor, lo, hi, n: int) -> torch.Tensor:
        """Random grid setpoints, uniform in lo..hi per axis.

        Args:
            worlds: (W,) int64 tensor on the device, the indices of the worlds that draw.
            lo: (2,) int64 tensor, the lowest (pan, tilt) grid index.
            hi: (2,) int64 tensor, the highest (pan, tilt) grid index (inclusive).
            n: Cameras per world.

        Returns:
            (W, n, 2) int64 setpoints on the step grid.
        """
        r = self.uniform(worlds, n, 2)
        return (lo + (r * (hi - lo + 1).float()).long()).clamp(lo, hi)

    def redraw(self, waypoints: torch.Tensor, arrived: torch.Tensor, first: int) -> None:
        """Fresh waypoints, in place, for the targets that arrived: only the worlds where one
        did draw, each m points, of which its arrived targets take theirs.

        Args:
            waypoints: (N, m, 2) float32 waypoints of every world, changed in place.
            arrived: (N, m) bool, the targets that reached their waypoint.
            first: The world index of the first row: 0 (a device World steps all its worlds).
        """
        worlds = torch.nonzero(arrived.any(dim=1)).flatten()
        fresh = self.points(worlds, waypoints.shape[1])
        waypoints[worlds] = torch.where(arrived[worlds, :, None], fresh, waypoints[worlds])


class WarpPhysics:
    """``num_worlds`` copies of ``sim``'s model on MuJoCo Warp (``device``), at rest: the
    physics of a `World` on the device (the interface of `amot_mj.sim.host.HostPhysics`,
    over torch tensors).

    State views (torch, sharing memory with Warp, no copies): `cam_xpos` (N, n, 3), `cam_xmat`
    (N, n, 3, 3), `target_pos` (N, m, 3).

    Args:
        sim: The host `amot_mj.sim.simulation.Simulation`: its model is copied to the device,
            its state starts every world, and it is the reference for the indices.
        num_worlds: N, the worlds.
        device: The Warp device: ``"cpu"``, ``"cuda"`` or ``"cuda:k"``.

    Raises:
        ImportError: MuJoCo Warp or Warp is not installed (the extra ``[gpu]``).
        UsageError: The worlds do not fit the device's free memory.
    """

    xp = torch


    def __init__(self, sim: Simulation, num_worlds: int, device: str):
        wp, mjw = import_warp()
        self._wp, self._mjw, self.device = wp, mjw, device
        self.num_worlds = self.E = num_worlds
        with wp.ScopedDevice(device):
            self._model = mjw.put_model(sim.model)
            probe = mjw.put_data(sim.model, sim.data, nworld=1)
            per_world = sum(v.capacity for v in vars(probe).values() if isinstance(v, wp.array))
            del probe
            check_world_memory(sim.model, num_worlds, device, per_world)
            self._data = mjw.put_data(sim.model, sim.data, nworld=num_worlds)
        d = self._data
        self._qpos, self._qvel = wp.to_torch(d.qpos), wp.to_torch(d.qvel)
        self._ctrl, self._time = wp.to_torch(d.ctrl), wp.to_torch(d.time)
        self._mocap = wp.to_torch(d.mocap_pos)  # (N, nmocap, 3)
        self._cam_xpos, self._cam_xmat = wp.to_torch(d.cam_xpos), wp.to_torch(d.cam_xmat)
        dev = self.torch_device = self._qpos.device
        as_t = lambda a: torch.as_tensor(np.asarray(a), device=dev)  # noqa: E731
        ids = np.asarray(sim.cam_ids)
        # the rig cameras are consecutive in the compiled model: a slice keeps them a view
        self._cam_sel = (slice(int(ids[0]), int(ids[-1]) + 1)
                         if np.array_equal(ids, np.arange(ids[0], ids[0] + len(ids)))
                         else as_t(ids).long())
        mocap = sim.mocap_ids
        self._mocap_ids = (torch.arange(mocap.start, mocap.stop, device=dev)
                           if isinstance(mocap, slice) else as_t(mocap).long())
        self._mocap_sel = mocap if isinstance(mocap, slice) else self._mocap_ids
        self._pan_q, self._tilt_q = as_t(sim.pan_qadr).long(), as_t(sim.tilt_qadr).long()
        self._pan_a, self._tilt_a = as_t(sim.pan_act).long(), as_t(sim.tilt_act).long()
        self._qpos0 = torch.as_tensor(sim.model.qpos0, dtype=torch.float32, device=dev)
        self._ctrl_idx = as_t(sim.index.ctrl_idx).long()
        self._step_rad = sim.index.step_rad

    def array(self, a: np.ndarray) -> torch.Tensor:
        """``a`` on the device.

        Args:
            a: A NumPy array.

        Returns:
            A torch tensor on the device: floats as float32 (MuJoCo Warp's precision), other
                dtypes as they are.
        """
        t = torch.as_tensor(a, device=self.torch_device)
        return t.float() if t.is_floating_point() else t

    def worlds(self, rows: slice) -> range:
        """The world indices of ``rows``.

        Args:
            rows: A slice of the worlds.

        Returns:
            The indices it selects, as a range over 0..N-1.
        """
        return range(self.E)[rows]

    # ---- state views ----
    @property
    def cam_xpos(self) -> torch.Tensor:
        """(N, n, 3): a view of Warp's ``cam_xpos`` where the rig cameras are consecutive."""
        return self._cam_xpos[:, self._cam_sel]

    @property
    def cam_xmat(self) -> torch.Tensor:
        """(N, n, 3, 3): MuJoCo's camera rotations (columns: the camera axes), a view."""
        return self._cam_xmat[:, self._cam_sel]

    @property
    def target_pos(self) -> torch.Tensor:
        """(N, m, 3): a view of Warp's ``mocap_pos``."""
        return self._mocap[:, self._mocap_sel]

    def target_xy(self, rows: slice = slice(None)) -> torch.Tensor:
        """The targets' ground positions.

        Args:
            rows: The worlds read (default: all).

        Returns:
            (N', m, 2) float32 ground positions in metres, a copy.
        """
        return self._mocap[rows][:, self._mocap_ids, :2]

    def world_frames(self, w: int):
        """The camera frames and target positions of world ``w`` alone.

        Args:
            w: The world's index.

        Returns:
            A tuple ``(cam_xpos, cam_xmat, target_pos)``: (n, 3), (n, 3, 3) and (m, 3) float32,
                metres and rotation matrices, views of Warp's state (as `cam_xpos`).
        """
        return self.cam_xpos[w], self.cam_xmat[w], self.target_pos[w]

    def frames(self, rows: slice = slice(None)):
        """The camera frames and target positions of ``rows``.

        Args:
            rows: The worlds read (default: all).

        Returns:
            A tuple ``(cam_xpos, cam_xmat, target_pos)``: (N', n, 3), (N', n, 3, 3) and
                (N', m, 3) float32, metres and rotation matrices, views of Warp's state (as
                `cam_xpos`).
        """
        return self.cam_xpos[rows], self.cam_xmat[rows], self.target_pos[rows]

    # ---- writing the state ----
    def set_target_xy(self, xy: torch.Tensor, rows: slice = slice(None)) -> None:
        """Move the targets of ``rows`` to new ground positions, in place (their height stays).

        Args:
            xy: (N', m, 2) ground positions in metres, one row per world of ``rows``.
            rows: The worlds changed (default: all).
        """
        self._mocap[rows, self._mocap_sel, :2] = xy

    def place(self, worlds: torch.Tensor, setpoints: torch.Tensor, xy: torch.Tensor,
              z: float) -> None:
        """Reset ``worlds``: joints at rest and still, time 0, joints and servos at the
        setpoints, the targets placed, then the kinematics (of every world).

        Args:
            worlds: (W,) int64 tensor on the device, the indices of the worlds reset.
            setpoints: (W, n, 2) pan and tilt in radians, for the joints and their servos.
            xy: (W, m, 2) the targets' ground positions in metres.
            z: The targets' centre height in metres.
        """
        sp = setpoints.float()
        q, c = self._qpos[worlds], self._ctrl[worlds]
        q[:] = self._qpos0
        q[:, self._pan_q], q[:, self._tilt_q] = sp[..., 0], sp[..., 1]
        c[:, self._pan_a], c[:, self._tilt_a] = sp[..., 0], sp[..., 1]
        self._qpos[worlds], self._ctrl[worlds] = q, c
        self._qvel[worlds] = 0.0
        self._time[worlds] = 0.0
        zs = torch.full((len(worlds), xy.shape[1], 1), z, device=self.torch_device)
        rows = self._mocap[worlds]
        rows[:, self._mocap_ids] = torch.cat([xy.float(), zs], dim=-1)
        self._mocap[worlds] = rows
        self.kinematics()

    # ---- physics ----
    def kinematics(self) -> None:
        """Positions and camera frames of the current joints (``kinematics`` and ``camlight``)."""
        with self._wp.ScopedDevice(self.device):
            self._mjw.kinematics(self._model, self._data)
            self._mjw.camlight(self._model, self._data)

    def step(self, substeps: int, rows: slice = slice(None), grid=None, xy=None) -> list[int]:
        """One control step of every world: the servos toward the setpoints and the targets
        moved where given, the substeps (``mujoco_warp.step``), then the final state's
        kinematics.

        Args:
            substeps: Physics steps per control step.
            rows: The worlds stepped: all of them (the device steps them together).
            grid: (N, n, 2) integer setpoints on the step grid (radians:
                ``grid x index.step_rad``); None: the servos keep theirs.
            xy: (N, m, 2) the targets' new ground positions in metres; None: they stay.

        Returns:
            An empty list: MuJoCo Warp keeps no warning counters, so no world is reported.

        Raises:
            ValueError: ``rows`` does not select every world.
        """
        if self.worlds(rows) != range(self.E):
            raise ValueError("WarpPhysics steps every world together; rows must be all of them")
        if grid is not None:
            ctrl = grid.reshape(len(grid), -1) * self._step_rad
            self._ctrl[rows, self._ctrl_idx] = ctrl.to(self._ctrl.dtype)
        if xy is not None:
            self.set_target_xy(xy, rows)
        with self._wp.ScopedDevice(self.device):
            for _ in range(substeps):
                self._mjw.step(self._model, self._data)
        self.kinematics()
        return []

    occluded = False  # the device backend models no occluders (the env refuses them)

    @staticmethod
    def line_of_sight(rows, cam_xpos, target_pos) -> None:
        """None: the device backend models no occluders (the env refuses them).

        Args:
            rows: The worlds tested (unused).
            cam_xpos: (N', n, 3) camera positions in metres (unused).
            target_pos: (N', m, 3) target centres in metres (unused).
        """
        return None
