"""BatchedMultiCameraEnv: the MultiCameraEnv world for N worlds at once on MuJoCo Warp.

The same MJCF, servo physics and substeps (``mujoco_warp.step``), the same target walk, geometry
and metrics, batched over worlds and kept on the device: observations, rewards, coverage and the
camera frames are torch tensors that share memory with Warp (``wp.to_torch``), so a trainer on the
same device reads them without copies.

Differences from `amot_mj.envs.MultiCameraEnv` (float64, one world): the batch works in float32
(MuJoCo Warp's precision), so joint angles and camera frames differ from the native ones by about
1e-6; a target within that distance of a frustum edge can be covered in one and not the other.
The control step, the reset and the sensing are the native env's own (`amot_mj.sim.world.World`,
run over torch tensors); the backend (`amot_mj.sim.warp`) supplies only the physics and the
random draws. Every random draw (initial targets, waypoints, random
poses) comes from a per-world stream on the device: a counter-based hash (splitmix64) of (reset
seed, world index, draw counter), so world k of a batch draws the same numbers whatever the batch
size, and the same seed gives the same batch. They are not NumPy's streams, so the batch does not
reproduce the native env's episodes unless their state and waypoints are set (`set_state`,
`set_waypoints`: what the equivalence test does).
Occluders are not supported yet (a ConfigError says so).

Requires the optional extra ``[gpu]`` (``mujoco-warp``, ``warp-lang``); runs on ``device="cpu"``
(Warp's CPU backend, for development and tests) or ``"cuda"``.
"""

from __future__ import annotations

import numbers
from typing import TYPE_CHECKING

import numpy as np

from amot_mj.config import Config
from amot_mj.devices import MAX_WORLDS, MEMORY_FACTOR, check_world_memory, free_memory
from amot_mj.devices import check_device as _check_device
from amot_mj.encoding import encode_rp
from amot_mj.envs.common import check_seed, env_config, refuse_layouts
from amot_mj.errors import ConfigError, UsageError, wrong_type
from amot_mj.sim.simulation import Simulation

if TYPE_CHECKING:
    import torch

# torch, MuJoCo Warp and the World are imported once a batch has passed its checks: importing
# them takes seconds, and a refused batch (too many worlds, no such device, occluders) needs none

__all__ = ["MAX_WORLDS", "MEMORY_FACTOR", "BatchedMultiCameraEnv", "check_device",
           "free_memory"]


def check_device(device) -> str:
    """Check a batch's ``device``.

    Args:
        device: ``cpu``, ``cuda`` or ``cuda:k`` (`amot_mj.devices.check_device`, worded for the
            library call).

    Returns:
        ``device``.

    Raises:
        UsageError: Not one of those, or no such CUDA device here.
    """
    return _check_device("device", device, flag="device=")


class BatchedMultiCameraEnv:
    """N MultiCameraEnv worlds stepped in one call each control step (see the module doc).

    ``reset(seed) -> (obs (N, n, 3m), info)``; ``step(actions (N, n) int) -> (obs, reward (N,),
    terminated (N,), truncated (N,), info)`` with ``info["coverage_matrix"]`` (N, n, m) and
    ``info["vdm2c"]`` (N,). A world whose episode ends is reset at once (its next observation is
    the new episode's first; ``info["final_obs"]`` holds the last one). Attributes ``cam_xpos``
    (N, n, 3), ``cam_xmat`` (N, n, 9) and ``target_pos`` (N, m, 3) are device tensors.

    Args:
        cfg: A `amot_mj.config.Config`, a preset name or a YAML path (no layout distribution,
            events or occluders).
        num_worlds: N, the worlds: an integer in 1..``MAX_WORLDS``.
        device: ``"cpu"`` (Warp's CPU backend), ``"cuda"`` or ``"cuda:k"``.

    Raises:
        ConfigError: The config has a layout distribution, events or occluders.
        UsageError: ``cfg`` is not a config, preset or path; ``num_worlds`` is not an integer in
            1..``MAX_WORLDS``; ``device`` is not a device here; or the worlds do not fit its
            free memory.
        ImportError: MuJoCo Warp or Warp is not installed (the extra ``[gpu]``).
    """

    def __init__(self, cfg: Config | str, num_worlds: int, device: str = "cpu"):
        self.cfg = env_config(cfg, "BatchedMultiCameraEnv")
        refuse_layouts(self.cfg, "BatchedMultiCameraEnv")
        if self.cfg.occluders:
            raise ConfigError("BatchedMultiCameraEnv does not model occluders yet; use "
                              "MultiCameraEnv (--backend native) for the *-occ presets")
        if isinstance(num_worlds, bool) or not isinstance(num_worlds, numbers.Integral) \
                or not 1 <= num_worlds <= MAX_WORLDS:
            raise UsageError(f"num_worlds={num_worlds!r:.80} must be an integer in "
                             f"1..{MAX_WORLDS}")
        num_worlds = int(num_worlds)
        check_device(device)
        self.num_worlds, self.device = num_worlds, device
        self.sim = Simulation(self.cfg)  # the same MJCF; host reference for indices and limits
        sim = self.sim
        sim.reset(np.random.default_rng(0))
        self.n, self.m = sim.n, sim.m
        check_world_memory(sim.model, num_worlds, device)  # a lower bound, before Warp loads
        import torch

        from amot_mj.sim.warp import DeviceDraws, WarpPhysics
        from amot_mj.sim.world import World

        self.physics = WarpPhysics(sim, num_worlds, device)
        dev = self.torch_device = self.physics.torch_device
        self.draws = DeviceDraws(self.cfg, num_worlds, dev)
        self.world = World(self.cfg, sim.index, self.physics,
                           np.broadcast_to(sim.home_tilt, (num_worlds, self.n)), self.draws)
        self._lo = torch.as_tensor(sim.grid_lo, device=dev).long()
        self._hi = torch.as_tensor(sim.grid_hi, device=dev).long()
        self._was_reset = False

    # ---- views ----
    @property
    def grid_idx(self) -> torch.Tensor:
        """(N, n, 2) every world's grid setpoints (the World's own tensor)."""
        return self.world.grid

    @property
    def waypoints(self) -> torch.Tensor:
        """(N, m, 2) every world's waypoints (the World's own tensor)."""
        return self.world.waypoints

    @property
    def t(self) -> torch.Tensor:
        """(N,) control steps since each world's reset."""
        return self.world.t

    @property
    def cam_xpos(self) -> torch.Tensor:
        """(N, n, 3): a view of Warp's ``cam_xpos`` (no copy) where the rig cameras are
        consecutive in the model, as in every arena we build."""
        return self.physics.cam_xpos

    @property
    def cam_xmat(self) -> torch.Tensor:
        """(N, n, 9) row-major, as MuJoCo's ``cam_xmat`` (a view, as ``cam_xpos``)."""
        return self.physics.cam_xmat.reshape(self.num_worlds, self.n, 9)

    @property
    def target_pos(self) -> torch.Tensor:
        """(N, m, 3): a view of Warp's ``mocap_pos``."""
        return self.physics.target_pos

    # ---- episodes ----
    def _reset_worlds(self, worlds: torch.Tensor) -> None:
        if len(worlds):
            self.world.reset(worlds, self.cfg.camera_init)

    def reset(self, seed: int | None = None):
        """Start a new episode in every world and return its first observation.

        Args:
            seed: A non-negative integer: reseeds every world's device stream and zeroes its
                draw counters; None: the current streams go on (seed 0 before any seed).

        Returns:
            A tuple ``(obs, info)`` of torch tensors on the device: obs (N, n, 3m) float32
                encoded relative positions; info ``coverage_matrix`` (N, n, m) bool and the
                metrics ``vdm2c``, ``m2c``, ``coverage`` (N,).

        Raises:
            UsageError: ``seed`` is neither a non-negative integer nor None.
        """
        import torch

        seed = check_seed(seed, "BatchedMultiCameraEnv.reset")
        if seed is not None:
            self.draws.seed(seed)
        self._reset_worlds(torch.arange(self.num_worlds, device=self.torch_device))
        self._was_reset = True
        return self._observe()

    def _world_index(self, world) -> int:
        if isinstance(world, bool) or not isinstance(world, numbers.Integral) \
                or not 0 <= world < self.num_worlds:
            raise UsageError(f"world={world!r:.80} must be an integer in 0..{self.num_worlds - 1}")
        return int(world)

    def _points(self, value, what: str) -> np.ndarray:
        """(m, 2) finite points inside the arena."""
        a = np.asarray(value)
        if a.shape != (self.m, 2) or a.dtype.kind not in "iuf":
            raise UsageError(f"{what} must be numbers of shape ({self.m}, 2), got {a.dtype} "
                             f"{a.shape}")
        size = self.cfg.arena_size
        if not np.isfinite(a).all() or (a < 0).any() or (a > size).any():
            raise UsageError(f"{what} must be finite and inside the arena [0, {size}]^2")
        return a

    def set_waypoints(self, world: int, waypoints) -> None:
        """Set world ``world``'s current waypoints (for tests against MultiCameraEnv).

        Args:
            world: The world's index, in 0..N-1.
            waypoints: (m, 2) numbers, ground points in metres inside the arena
                [0, ``arena_size``]^2.

        Raises:
            UsageError: ``world`` is out of range, or ``waypoints`` has the wrong shape or type,
                or is not finite and inside the arena.
        """
        import torch

        world = self._world_index(world)
        self.waypoints[world] = torch.as_tensor(self._points(waypoints, "waypoints"),
                                                dtype=torch.float32, device=self.torch_device)

    def set_state(self, world: int, grid_idx, target_xy, waypoints) -> None:
        """Put world ``world`` in the state of a native env: its joints and servos at the grid
        setpoints, at rest, its targets and waypoints placed; `step` may follow (as after
        `reset`).

        Args:
            world: The world's index, in 0..N-1.
            grid_idx: (n, 2) integer (pan, tilt) setpoints on the step grid (setpoint /
                ``step_deg``), within the joint ranges.
            target_xy: (m, 2) the targets' ground positions in metres, inside the arena.
            waypoints: (m, 2) the targets' waypoints in metres, inside the arena.

        Raises:
            UsageError: ``world`` is out of range, or an array has the wrong shape or type or
                lies outside its range (nothing is changed then).
        """
        import torch

        dev = self.torch_device
        world = self._world_index(world)
        grid = np.asarray(grid_idx)
        lo, hi = self._lo.cpu().numpy(), self._hi.cpu().numpy()
        if grid.shape != (self.n, 2) or grid.dtype.kind not in "iu" or (grid < lo).any() \
                or (grid > hi).any():
            raise UsageError(f"grid_idx must be integers of shape ({self.n}, 2) with pan in "
                             f"{lo[0]}..{hi[0]} and tilt in {lo[1]}..{hi[1]} (setpoint / "
                             f"step_deg), got {grid.dtype} {grid.shape}")
        xy = torch.as_tensor(self._points(target_xy, "target_xy"), dtype=torch.float32,
                             device=dev)
        self._points(waypoints, "waypoints")
        self.grid_idx[world] = torch.as_tensor(grid, dtype=torch.long, device=dev)
        w = torch.tensor([world], device=dev)
        self.physics.place(w, self.grid_idx[w] * self.sim.step_rad, xy[None], self.sim.z_target)
        self.set_waypoints(world, waypoints)
        self._was_reset = True

    def step(self, actions):
        """Advance every world by one control step.

        Each camera's grid setpoint moves one step per axis, the servos run ``cfg.substeps``
        physics steps and the targets walk. Worlds whose episode reaches ``episode_steps`` are
        reset at once.

        Args:
            actions: (N, n) integer tensor or array, each in 0..8:
                ``a = 3 (pan + 1) + (tilt + 1)``.

        Returns:
            A tuple ``(obs, reward, terminated, truncated, info)`` of torch tensors on the
                device: obs (N, n, 3m) float32 (the new episode's first where a world was
                reset); reward (N,) the step's VDM2C; terminated (N,) bool, all False;
                truncated (N,) bool, the worlds whose episode ended; info as `reset`'s, of the
                step, plus ``final_obs`` (N, n, 3m), every world's observation before the
                resets, on the steps where an episode ended.

        Raises:
            RuntimeError: Neither `reset` nor `set_state` has run.
            ArgumentTypeError: ``actions`` does not convert to a tensor (also a TypeError).
            UsageError: ``actions`` has the wrong shape, is not integer, or lies outside 0..8
                (also a ValueError).
        """
        import torch

        if not self._was_reset:
            raise RuntimeError("step() called before reset(); call reset() first")
        try:
            a = torch.as_tensor(actions, device=self.torch_device)
        except (TypeError, ValueError, RuntimeError) as err:
            raise wrong_type("BatchedMultiCameraEnv.step", "actions", actions,
                             f"an integer tensor or array of shape ({self.num_worlds}, "
                             f"{self.n}) ({err})") from None
        if a.shape != (self.num_worlds, self.n) or a.dtype not in (torch.int64, torch.int32,
                                                                  torch.int16, torch.int8,
                                                                  torch.uint8):
            raise UsageError(f"actions must be an integer tensor of shape ({self.num_worlds}, "
                             f"{self.n}), got {tuple(a.shape)} {a.dtype}")
        if bool(((a < 0) | (a > 8)).any()):
            raise UsageError("actions must lie in 0..8 (a = 3 (pan + 1) + (tilt + 1))")
        self.world.step(a.long())
        obs, info = self._observe()
        reward = info["vdm2c"].clone()
        truncated = self.t >= self.cfg.episode_steps
        terminated = torch.zeros_like(truncated)
        if bool(truncated.any()):
            info["final_obs"] = obs.clone()
            done = torch.nonzero(truncated).flatten()
            self._reset_worlds(done)
            obs, _ = self._observe()  # info stays the step's; obs is the new episodes' first
        return obs, reward, terminated, truncated, info

    def _observe(self):
        """The core's sensing on the device: the encoded observation (N, n, 3m) float32 and the
        coverage matrix and step metrics (N,)."""
        g = self.world.observe()
        obs = encode_rp(self.cfg, g).reshape(self.num_worlds, self.n, 3 * self.m)
        return obs, {"coverage_matrix": g.covered, **g.metrics}
