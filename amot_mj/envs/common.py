"""Shared pieces of the environments: observation encoding, action validation, seeding."""

from __future__ import annotations

import functools
import math
import numbers

import numpy as np

from amot_mj.config import Config
from amot_mj.sim.simulation import N_ACTIONS, Observation

RP_FEATURES = ("yaw", "pitch", "distance")


def rp_scales(cfg: Config) -> np.ndarray:
    """Divisors of (yaw, pitch, distance): half FoVs (rad) and max_range, so that a target inside
    the frustum has |yaw|, |pitch| < 1 and a target at the range limit has distance ~1."""
    hx, hy = cfg.half_fov
    return np.array([hx, hy, cfg.max_range])


def rp_bounds(cfg: Config) -> tuple[np.ndarray, np.ndarray]:
    """Bounds of one encoded rp triple (float32)."""
    sx, sy, sd = rp_scales(cfg)
    s = cfg.arena_size
    max_dist = math.sqrt(2 * s * s + cfg.camera_height ** 2) / sd + 1.0
    high = np.array([math.pi / sx, math.pi / sy, max_dist], dtype=np.float32)
    low = np.array([-math.pi / sx, -math.pi / sy, 0.0], dtype=np.float32)
    return low, high


@functools.lru_cache(maxsize=64)
def _scales(cfg: Config) -> tuple[float, float, float]:
    return tuple(float(v) for v in rp_scales(cfg))


def encode_rp(cfg: Config, obs: Observation) -> np.ndarray:
    """(n, m, 3) float32: yaw / (hfov/2), pitch / (vfov/2), distance / max_range."""
    rp = np.empty(obs.yaw.shape + (3,), dtype=np.float32)
    sx, sy, sd = _scales(cfg)
    rp[..., 0] = obs.yaw / sx
    rp[..., 1] = obs.pitch / sy
    rp[..., 2] = obs.dist / sd
    return rp


def check_action(action, where: str = "action") -> int:
    """An action must be an integer in 0..8 (Python or NumPy int, or a 0-d integer array)."""
    if type(action) is int and 0 <= action < N_ACTIONS:  # fast path
        return action
    if isinstance(action, np.ndarray) and action.ndim == 0:
        action = action[()]
    if isinstance(action, (bool, np.bool_)) or not isinstance(action, numbers.Integral):
        raise TypeError(f"{where} must be an integer in 0..{N_ACTIONS - 1}, got {action!r} "
                        f"of type {type(action).__name__}")
    a = int(action)
    if not 0 <= a < N_ACTIONS:
        raise ValueError(f"{where}={a} is outside 0..{N_ACTIONS - 1} "
                         "(a = 3 * (pan + 1) + (tilt + 1), pan/tilt in {-1, 0, 1})")
    return a


def step_info(obs: Observation) -> dict:
    """The per-step info every environment reports."""
    return {**obs.metrics, "coverage_matrix": obs.covered.copy()}


class SimEnvMixin:
    """What every environment shares: ``model`` / ``data`` of its `Simulation` (read-only use),
    ``render()`` (a tiled RGB frame, with ``render_mode="rgb_array"``) and ``close()``."""

    sim = None
    geometry = None
    render_mode: str | None = None
    _renderer = None

    @property
    def model(self):
        return self.sim.model

    @property
    def data(self):
        return self.sim.data

    def render(self):
        if self.render_mode is None:
            return None
        from amot_mj.render.frames import FrameRenderer

        if self._renderer is None:
            self._renderer = FrameRenderer.for_sim(self.sim)
        g = self.geometry
        return self._renderer.frame(self.data.qpos, self.data.mocap_pos, g.covered, None,
                                    f"t={self.sim.t}  VDM2C {100 * g.metrics['vdm2c']:.1f}")

    def close(self):
        if self._renderer is not None:
            self._renderer.close()
            self._renderer = None
