"""BatchedMultiCameraEnv: the MultiCameraEnv world for N worlds at once on MuJoCo Warp.

The same MJCF, servo physics and substeps (``mujoco_warp.step``), the same target walk, geometry
and metrics, batched over worlds and kept on the device: observations, rewards, coverage and the
camera frames are torch tensors that share memory with Warp (``wp.to_torch``), so a trainer on the
same device reads them without copies.

Differences from `amot_mj.envs.MultiCameraEnv` (float64, one world): the batch works in float32
(MuJoCo Warp's precision), so joint angles and camera frames differ from the native ones by about
1e-6; a target within that distance of a frustum edge can be covered in one and not the other.
Every random draw (initial targets, waypoints, random poses) comes from a per-world stream on the
device: a counter-based hash (splitmix64) of (reset seed, world index, draw counter), so world k
of a batch draws the same numbers whatever the batch size, and the same seed gives the same batch.
They are not NumPy's streams, so the batch does not reproduce the native env's episodes unless
their state and waypoints are set (`set_state`, `set_waypoints`: what the equivalence test does).
Occluders are not supported yet (a ConfigError says so).

Requires the optional extra ``[gpu]`` (``mujoco-warp``, ``warp-lang``); runs on ``device="cpu"``
(Warp's CPU backend, for development and tests) or ``"cuda"``.
"""

from __future__ import annotations

import math
import numbers

import numpy as np
import torch

from amot_mj.cli import cuda_device_count
from amot_mj.config import Config, load_config
from amot_mj.errors import ConfigError, UsageError
from amot_mj.sim.simulation import Simulation

MAX_WORLDS = 2 ** 20  # worlds of one batch, whatever the device's memory
# Bytes a world takes beyond MuJoCo Warp's own data (its arrays, summed from a one-world probe):
# the step's temporaries and the env's tensors (sensing's (n, n, m) angles among them); a batch
# is refused unless MEMORY_FACTOR x its data fits in the device's free memory.
MEMORY_FACTOR = 4


def free_memory(device: str) -> int:
    """Bytes free on ``device`` (host: MemAvailable of /proc/meminfo; a GPU: Warp's count)."""
    wp, _ = _import_warp()
    if device == "cpu":
        try:
            with open("/proc/meminfo") as f:
                for line in f:
                    if line.startswith("MemAvailable:"):
                        return int(line.split()[1]) * 1024
        except OSError:
            pass
    return int(wp.get_device(device).free_memory)


def check_device(device) -> str:
    """``device`` is ``cpu``, ``cuda`` or ``cuda:k`` and exists here; UsageError otherwise."""
    if not isinstance(device, str) or not (device in ("cpu", "cuda") or (
            device.startswith("cuda:") and device[5:].isdigit())):
        raise UsageError(f"device={device!r:.80} is not 'cpu' or 'cuda[:k]'")
    if device != "cpu":
        count = cuda_device_count()
        if (int(device[5:]) if ":" in device else 0) >= count:
            raise UsageError(f"device={device!r}: this machine has {count} CUDA device(s); "
                             "use device='cpu' (or --device cpu)")
    return device


def _check_seed(seed) -> int | None:
    if seed is None:
        return None
    if isinstance(seed, bool) or not isinstance(seed, numbers.Integral) or seed < 0:
        raise UsageError(f"seed={seed!r:.80} must be a non-negative integer or None")
    return int(seed)


def _import_warp():
    try:
        import mujoco_warp as mjw
        import warp as wp
    except ImportError as err:  # pragma: no cover - depends on the install
        raise ImportError(f"BatchedMultiCameraEnv needs MuJoCo Warp ({err}); install the extra: "
                          "pip install -e '.[gpu]'") from None
    return wp, mjw


def relative_angles(cam_xpos, cam_xmat, target_pos):
    """(yaw, pitch, dist) (N, n, m) from cam_xpos (N, n, 3), cam_xmat (N, n, 3, 3) (columns:
    camera axes), target_pos (N, m, 3); the formulas of `amot_mj.geometry`."""
    delta = target_pos[:, None, :, :] - cam_xpos[:, :, None, :]  # (N, n, m, 3)
    c = torch.einsum("nilk,nijl->nijk", cam_xmat, delta)  # R^T delta
    yaw = torch.atan2(c[..., 0], -c[..., 2])
    pitch = torch.atan2(c[..., 1], -c[..., 2])
    return yaw, pitch, torch.linalg.vector_norm(c, dim=-1)


def sense(cfg: Config, cam_xpos, cam_xmat, target_pos):
    """The sensing core batched on the device: (yaw, pitch, dist, covered, vdm2c, m2c, coverage)
    with covered (N, n, m) bool and the metrics (N,)."""
    yaw, pitch, dist = relative_angles(cam_xpos, cam_xmat, target_pos)
    delta = target_pos[:, None, :, :] - cam_xpos[:, :, None, :]
    rng = torch.linalg.vector_norm(delta[..., :2] if cfg.range_metric == "ground" else delta,
                                   dim=-1)
    hx, hy = cfg.half_fov
    covered = (yaw.abs() < hx) & (pitch.abs() < hy) & (rng <= cfg.max_range)
    v = -delta / torch.linalg.vector_norm(delta, dim=-1, keepdim=True)  # (N, n, m, 3) to cameras
    cos = torch.einsum("namk,nbmk->nabm", v, v).clamp(-1.0, 1.0)
    tri = torch.arccos(cos)  # (N, n, n, m)
    both = covered[:, :, None, :] & covered[:, None, :, :]
    theta = torch.where(both, tri, torch.zeros_like(tri)).amax(dim=(1, 2))  # (N, m)
    count = covered.sum(dim=1)
    two = count >= 2
    score = torch.where(two, theta.clamp(max=math.pi / 2) / (math.pi / 2), torch.zeros_like(theta))
    m = covered.shape[-1]
    return (yaw, pitch, dist, covered, score.sum(-1) / m, two.sum(-1) / m, (count >= 1).sum(-1) / m)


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


def _splitmix_uniform(seed: int, world: torch.Tensor, index: torch.Tensor) -> torch.Tensor:
    """float64 uniforms in [0, 1): a counter-based stream per world, hash(hash(hash(seed) ^
    world) ^ index) with splitmix64's mixer."""
    s = _mix(torch.tensor(seed, dtype=torch.long, device=world.device))
    z = _mix(_mix(s ^ world) ^ index)
    return _shr(z, 11).to(torch.float64) / float(1 << 53)


class BatchedMultiCameraEnv:
    """N MultiCameraEnv worlds stepped in one call each control step (see the module doc).

    ``reset(seed) -> (obs (N, n, 3m), info)``; ``step(actions (N, n) int) -> (obs, reward (N,),
    terminated (N,), truncated (N,), info)`` with ``info["coverage_matrix"]`` (N, n, m) and
    ``info["vdm2c"]`` (N,). A world whose episode ends is reset at once (its next observation is
    the new episode's first; ``info["final_obs"]`` holds the last one). Attributes ``cam_xpos``
    (N, n, 3), ``cam_xmat`` (N, n, 9) and ``target_pos`` (N, m, 3) are device tensors.
    """

    def __init__(self, cfg: Config | str, num_worlds: int, device: str = "cpu"):
        self.cfg = load_config(cfg) if isinstance(cfg, str) else cfg
        if self.cfg.occluders:
            raise ConfigError("BatchedMultiCameraEnv does not model occluders yet; use "
                              "MultiCameraEnv (--backend native) for the *-occ presets")
        if isinstance(num_worlds, bool) or not isinstance(num_worlds, numbers.Integral) \
                or not 1 <= num_worlds <= MAX_WORLDS:
            raise UsageError(f"num_worlds={num_worlds!r:.80} must be an integer in "
                             f"1..{MAX_WORLDS}")
        num_worlds = int(num_worlds)
        check_device(device)
        wp, mjw = _import_warp()
        self._wp, self._mjw = wp, mjw
        self.num_worlds, self.device = num_worlds, device
        self.sim = Simulation(self.cfg)  # the same MJCF; host reference for indices and limits
        sim = self.sim
        sim.reset(np.random.default_rng(0))
        self.n, self.m = sim.n, sim.m
        with wp.ScopedDevice(device):
            self._model = mjw.put_model(sim.model)
            probe = mjw.put_data(sim.model, sim.data, nworld=1)
            per_world = sum(v.capacity for v in vars(probe).values() if isinstance(v, wp.array))
            del probe
            need, free = MEMORY_FACTOR * per_world * num_worlds, free_memory(device)
            if need > free:
                raise UsageError(f"num_worlds={num_worlds} needs about {need / 2 ** 30:.2f} GiB "
                                 f"on {device} ({MEMORY_FACTOR} x {per_world} bytes a world), "
                                 f"more than the {free / 2 ** 30:.2f} GiB free; use at most "
                                 f"{max(free // (MEMORY_FACTOR * per_world), 1)} worlds")
            self._data = mjw.put_data(sim.model, sim.data, nworld=num_worlds)
        d = self._data
        self._qpos, self._qvel = wp.to_torch(d.qpos), wp.to_torch(d.qvel)
        self._ctrl = wp.to_torch(d.ctrl)
        self._mocap = wp.to_torch(d.mocap_pos)  # (N, nmocap, 3)
        self._cam_xpos, self._cam_xmat = wp.to_torch(d.cam_xpos), wp.to_torch(d.cam_xmat)
        self._time = wp.to_torch(d.time)
        dev = self._qpos.device
        self.torch_device = dev
        as_t = lambda a: torch.as_tensor(np.asarray(a), device=dev)  # noqa: E731
        self._cam_ids = as_t(sim.cam_ids).long()
        ids = np.asarray(sim.cam_ids)
        # the rig cameras are consecutive in the compiled model: a slice keeps them a view
        self._cam_sel = (slice(int(ids[0]), int(ids[-1]) + 1)
                         if np.array_equal(ids, np.arange(ids[0], ids[0] + len(ids)))
                         else self._cam_ids)
        mocap = sim.mocap_ids
        self._mocap_ids = (torch.arange(mocap.start, mocap.stop, device=dev)
                           if isinstance(mocap, slice) else as_t(mocap).long())
        self._mocap_sel = mocap if isinstance(mocap, slice) else self._mocap_ids
        self._pan_q, self._tilt_q = as_t(sim.pan_qadr).long(), as_t(sim.tilt_qadr).long()
        self._pan_a, self._tilt_a = as_t(sim.pan_act).long(), as_t(sim.tilt_act).long()
        self._lo = as_t([sim.pan_lim[0], sim.tilt_lim[0]]).long()
        self._hi = as_t([sim.pan_lim[1], sim.tilt_lim[1]]).long()
        self._delta = as_t(sim._delta).long()  # (9, 2): action -> (pan, tilt) step
        self._home_tilt = as_t(sim.home_tilt).long()
        self.grid_idx = torch.zeros(num_worlds, self.n, 2, dtype=torch.long, device=dev)
        self.waypoints = torch.zeros(num_worlds, self.m, 2, device=dev)
        self.t = torch.zeros(num_worlds, dtype=torch.long, device=dev)
        self._qpos0 = torch.as_tensor(sim.model.qpos0, dtype=torch.float32, device=dev)
        self._seed = 0
        self._was_reset = False
        self._draws = torch.zeros(num_worlds, dtype=torch.long, device=dev)  # per-world counter
        self._world = torch.arange(num_worlds, dtype=torch.long, device=dev)

    # ---- views ----
    @property
    def cam_xpos(self) -> torch.Tensor:
        """(N, n, 3): a view of Warp's ``cam_xpos`` (no copy) where the rig cameras are
        consecutive in the model, as in every arena we build."""
        return self._cam_xpos[:, self._cam_sel]

    @property
    def cam_xmat(self) -> torch.Tensor:
        """(N, n, 9) row-major, as MuJoCo's ``cam_xmat`` (a view, as ``cam_xpos``)."""
        return self._cam_xmat[:, self._cam_sel].reshape(self.num_worlds, self.n, 9)

    @property
    def target_pos(self) -> torch.Tensor:
        """(N, m, 3): a view of Warp's ``mocap_pos``."""
        return self._mocap[:, self._mocap_sel]

    # ---- episodes ----
    def _rand(self, worlds: torch.Tensor, *shape) -> torch.Tensor:
        """Uniform [0, 1) numbers (len(worlds), *shape), each world from its own stream."""
        k = int(np.prod(shape)) if shape else 1
        idx = self._draws[worlds, None] + torch.arange(k, device=self.torch_device)
        self._draws[worlds] += k
        u = _splitmix_uniform(self._seed, self._world[worlds, None], idx)
        return u.reshape(len(worlds), *shape).to(torch.float32)

    def _uniform(self, worlds: torch.Tensor, *shape) -> torch.Tensor:
        lo, hi = self.cfg.waypoint_margin, self.cfg.arena_size - self.cfg.waypoint_margin
        return lo + (hi - lo) * self._rand(worlds, *shape)

    def _reset_worlds(self, worlds: torch.Tensor) -> None:
        k = len(worlds)
        if k == 0:
            return
        self._qpos[worlds] = self._qpos0
        self._qvel[worlds] = 0.0
        self._time[worlds] = 0.0
        xy = self._uniform(worlds, self.m, 2)
        self.waypoints[worlds] = self._uniform(worlds, self.m, 2)
        grid = torch.zeros(k, self.n, 2, dtype=torch.long, device=self.torch_device)
        if self.cfg.camera_init == "home":
            grid[:, :, 1] = self._home_tilt
        else:
            r = self._rand(worlds, self.n, 2)
            grid = (self._lo + (r * (self._hi - self._lo + 1).float()).long()).clamp(self._lo,
                                                                                      self._hi)
        self.grid_idx[worlds] = grid
        self._apply_setpoints(worlds, qpos_too=True)
        z = self.sim.z_target
        pos = torch.cat([xy, torch.full((k, self.m, 1), z, device=self.torch_device)], dim=-1)
        rows = self._mocap[worlds]
        rows[:, self._mocap_ids] = pos
        self._mocap[worlds] = rows
        self.t[worlds] = 0

    def _apply_setpoints(self, worlds=None, qpos_too: bool = False) -> None:
        sp = self.grid_idx.float() * self.sim.step_rad  # (N, n, 2)
        w = slice(None) if worlds is None else worlds
        ctrl = self._ctrl[w]
        ctrl[:, self._pan_a] = sp[w][..., 0]
        ctrl[:, self._tilt_a] = sp[w][..., 1]
        self._ctrl[w] = ctrl
        if qpos_too:
            q = self._qpos[w]
            q[:, self._pan_q] = sp[w][..., 0]
            q[:, self._tilt_q] = sp[w][..., 1]
            self._qpos[w] = q

    def _kinematics(self) -> None:
        with self._wp.ScopedDevice(self.device):
            self._mjw.kinematics(self._model, self._data)
            self._mjw.camlight(self._model, self._data)

    def reset(self, seed: int | None = None):
        """Start a new episode in every world and return its first observation.

        ``seed`` (an int, or None to continue the current streams) reseeds every world's device
        stream and zeroes its draw counters. Returns ``(obs, info)``: obs (N, n, 3m) float32 encoded
        relative positions, info the coverage matrix (N, n, m) and the metrics ``vdm2c``, ``m2c``,
        ``coverage`` (N,)."""
        seed = _check_seed(seed)
        if seed is not None:
            self._seed = seed % 2 ** 63
            self._draws.zero_()
        self._reset_worlds(torch.arange(self.num_worlds, device=self.torch_device))
        self._kinematics()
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
        """Set world ``world``'s current waypoints (m, 2) (for tests against MultiCameraEnv)."""
        world = self._world_index(world)
        self.waypoints[world] = torch.as_tensor(self._points(waypoints, "waypoints"),
                                                dtype=torch.float32, device=self.torch_device)

    def set_state(self, world: int, grid_idx, target_xy, waypoints) -> None:
        """Put world ``world`` in the state of a native env: grid setpoints (n, 2), targets
        (m, 2) and waypoints (m, 2); joints at the setpoints, at rest."""
        dev = self.torch_device
        world = self._world_index(world)
        grid = np.asarray(grid_idx)
        lo, hi = self._lo.cpu().numpy(), self._hi.cpu().numpy()
        if grid.shape != (self.n, 2) or grid.dtype.kind not in "iu" or (grid < lo).any() \
                or (grid > hi).any():
            raise UsageError(f"grid_idx must be integers of shape ({self.n}, 2) with pan in "
                             f"{lo[0]}..{hi[0]} and tilt in {lo[1]}..{hi[1]} (setpoint / "
                             f"step_deg), got {grid.dtype} {grid.shape}")
        target_xy = self._points(target_xy, "target_xy")
        self._points(waypoints, "waypoints")
        self.grid_idx[world] = torch.as_tensor(grid, dtype=torch.long, device=dev)
        w = torch.tensor([world], device=dev)
        self._qvel[w] = 0.0
        self._apply_setpoints(w, qpos_too=True)
        rows = self._mocap[w]
        rows[0, self._mocap_ids, :2] = torch.as_tensor(np.asarray(target_xy), dtype=torch.float32,
                                                       device=dev)
        self._mocap[w] = rows
        self.set_waypoints(world, waypoints)
        self._kinematics()
        self._was_reset = True

    def _move_targets(self) -> torch.Tensor:
        """Each target walks target_speed toward its waypoint; on arrival it stops there and a
        new waypoint is drawn. Returns the (N, m) arrivals."""
        pos = self._mocap[:, self._mocap_ids, :2]
        delta = self.waypoints - pos
        dist = torch.linalg.vector_norm(delta, dim=-1)
        speed = self.cfg.target_speed
        arrived = dist <= speed
        step = delta * (speed / dist.clamp(min=1e-12))[..., None]
        self._mocap[:, self._mocap_sel, :2] = torch.where(arrived[..., None], self.waypoints,
                                                           pos + step)  # in place, no copy
        if bool(arrived.any()):
            worlds = torch.nonzero(arrived.any(dim=1)).flatten()
            fresh = self._uniform(worlds, self.m, 2)  # only the worlds where a target arrived
            wp = self.waypoints[worlds]
            self.waypoints[worlds] = torch.where(arrived[worlds, :, None], fresh, wp)
        return arrived

    def step(self, actions):
        """Advance every world by one control step.

        ``actions`` (N, n) integers in 0..8, ``a = 3 (pan + 1) + (tilt + 1)``: each camera's grid
        setpoint moves one step per axis, the servos run ``cfg.substeps`` physics steps and the
        targets walk. Returns ``(obs, reward, terminated, truncated, info)`` with reward the VDM2C
        (N,), the flags (N,) bool; worlds whose episode ends are reset at once, their last
        observation in ``info["final_obs"]``. Raises RuntimeError before `reset`, TypeError /
        ValueError for bad actions."""
        if not self._was_reset:
            raise RuntimeError("step() called before reset(); call reset() first")
        try:
            a = torch.as_tensor(actions, device=self.torch_device)
        except (TypeError, ValueError, RuntimeError) as err:
            raise TypeError(f"actions must be an integer tensor or array of shape "
                            f"({self.num_worlds}, {self.n}) ({err})") from None
        if a.shape != (self.num_worlds, self.n) or a.dtype not in (torch.int64, torch.int32,
                                                                  torch.int16, torch.int8,
                                                                  torch.uint8):
            raise ValueError(f"actions must be an integer tensor of shape ({self.num_worlds}, "
                             f"{self.n}), got {tuple(a.shape)} {a.dtype}")
        if bool(((a < 0) | (a > 8)).any()):
            raise ValueError("actions must lie in 0..8 (a = 3 (pan + 1) + (tilt + 1))")
        self.grid_idx = torch.minimum(torch.maximum(self.grid_idx + self._delta[a.long()],
                                                    self._lo), self._hi)
        self._apply_setpoints()
        self._move_targets()
        with self._wp.ScopedDevice(self.device):
            for _ in range(self.cfg.substeps):
                self._mjw.step(self._model, self._data)
        self._kinematics()
        self.t += 1
        obs, info = self._observe()
        reward = info["vdm2c"].clone()
        truncated = self.t >= self.cfg.episode_steps
        terminated = torch.zeros_like(truncated)
        if bool(truncated.any()):
            info["final_obs"] = obs.clone()
            done = torch.nonzero(truncated).flatten()
            self._reset_worlds(done)
            self._kinematics()
            obs, _ = self._observe()  # info stays the step's; obs is the new episodes' first
        return obs, reward, terminated, truncated, info

    def _observe(self):
        cfg = self.cfg
        xmat = self._cam_xmat[:, self._cam_sel]  # (N, n, 3, 3)
        yaw, pitch, dist, covered, vdm2c, m2c, cov = sense(cfg, self.cam_xpos, xmat,
                                                           self.target_pos)
        hx, hy = cfg.half_fov
        rp = torch.stack([yaw / hx, pitch / hy, dist / cfg.max_range], dim=-1)  # (N, n, m, 3)
        obs = rp.reshape(self.num_worlds, self.n, 3 * self.m).float()
        return obs, {"coverage_matrix": covered, "vdm2c": vdm2c, "m2c": m2c, "coverage": cov}


class BatchedVec:
    """`amot_mj.marl.vec.VecMultiCamera`'s interface over a `BatchedMultiCameraEnv`, kept on the
    device: ``reset() -> obs (E, n, 3m), state (E, 3nm)``, ``step(actions (E, n)) -> obs, state,
    reward (E,), done (E,), finished, (final_obs, final_state)``, every array a torch tensor on
    the env's device (no host copy; ``finished``, the (return, mean VDM2C) of the episodes that
    ended, is the one host list, built only on the steps where episodes end). MAPPO's resident
    loop (`amot_mj.marl.mappo`) consumes these tensors directly. The worlds' targets draw from one
    device stream seeded with the run's first training seed (`amot_mj.seeds`, stream and
    training seed as the native copies).
    """

    def __init__(self, cfg: Config, n_envs: int, seed: int, stream: str = "mappo",
                 device: str = "cpu"):
        from amot_mj import seeds

        self.env = BatchedMultiCameraEnv(cfg, n_envs, device)
        self.n, self.m, self.n_envs = self.env.n, self.env.m, n_envs
        self.device = self.env.torch_device
        self.seed, self.stream, self.episodes = seed, stream, 0
        self._first_seed = seeds.training_seed(stream, seed, 0)
        self.ep_return = torch.zeros(n_envs, dtype=torch.float64, device=self.device)
        self.ep_len = torch.zeros(n_envs, dtype=torch.long, device=self.device)

    def _state(self, obs: torch.Tensor) -> torch.Tensor:
        return obs.reshape(self.n_envs, -1)

    def reset(self):
        """Start the next episodes of all copies (seeds from the run's stream); returns ``(obs (E,
        n, 3m), state (E, 3nm))``."""
        obs, _ = self.env.reset(seed=(self._first_seed + self.episodes) % 2 ** 63)
        self.episodes += self.n_envs
        return obs, self._state(obs)

    def step(self, actions: torch.Tensor):
        """Step every copy with ``actions`` (E, n) in 0..8.

        Returns ``(obs, state, reward (E,), done (E,), finished, (final_obs, final_state))``:
        ``finished`` lists the (return, mean VDM2C) of the episodes that ended on this step, and
        ``final_obs`` / ``final_state`` hold those copies' last observations (zeros elsewhere);
        ended copies are already reset in ``obs`` and ``state``."""
        obs, reward, _, done, info = self.env.step(actions)
        self.ep_return += reward.double()
        self.ep_len += 1
        finished = []
        final_obs = torch.zeros_like(obs)
        if bool(done.any()):
            final_obs[done] = info["final_obs"][done]
            ret, length = self.ep_return[done], self.ep_len[done]
            finished = [(float(r), float(r / k)) for r, k in zip(ret.tolist(), length.tolist(), strict=True)]
            self.ep_return[done] = 0.0
            self.ep_len[done] = 0
            self.episodes += len(finished)
        return obs, self._state(obs), reward, done, finished, (final_obs, self._state(final_obs))
