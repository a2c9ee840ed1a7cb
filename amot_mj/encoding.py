"""Actions and observation features: what the numbers an agent sends and sees mean.

Below the environments and the policies, which both use it; numpy and the config only.

Actions: ``a = 3 (pan + 1) + (tilt + 1)`` in 0..8 with pan, tilt in {-1, 0, +1}. Pan +1 turns
``step_deg`` counter-clockwise seen from above (image-left), tilt +1 turns up; 4 stays.

Features of target j seen by camera i (``rp_ij``, float32): yaw / (hfov / 2),
pitch / (vfov / 2), 3D distance / max_range. A target is inside the frustum exactly when both
angle features lie in (-1, 1). The distance is the 3D distance while the range limit is, by
default, on the ground (``range_metric: ground``), so a covered target's distance feature
reaches up to ``sqrt(max_range^2 + dh^2) / max_range`` (dh: camera height above the target
centre; 1.22 for the presets), see `max_covered_distance_feature`.

Entity features (`entity_features`, the layout-free coordinator's input): per (camera, target)
pair, ``rp_ij``, then the unit vector from target j to camera i in the world frame (the angle
between two cameras' vectors on one target is their triangulation angle), then 1 where both
are present; all seven are 0 for a pair with an absent camera or target.
"""

from __future__ import annotations

import functools
import math
import numbers

import numpy as np

from amot_mj.config import Config
from amot_mj.errors import UsageError, wrong_type

N_ACTIONS = 9
STAY = 4
RP_FEATURES = ("yaw", "pitch", "distance")
ENTITY_FEATURES = RP_FEATURES + ("to_camera_x", "to_camera_y", "to_camera_z", "present")


def decode_actions(actions: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Action a in 0..8 -> (pan direction, tilt direction), each in {-1, 0, +1}.

    Args:
        actions: Integer actions in 0..8, any shape (an array, or a scalar).

    Returns:
        The pan and the tilt directions, integer arrays of the shape of ``actions``, each in
            {-1, 0, +1}.
    """
    a = np.asarray(actions)
    return a // 3 - 1, a % 3 - 1


def encode_actions(pan, tilt) -> np.ndarray:
    """(pan, tilt) directions in {-1, 0, 1} (arrays) -> actions in 0..8.

    Args:
        pan: Pan directions in {-1, 0, 1} (+1: counter-clockwise seen from above).
        tilt: Tilt directions in {-1, 0, 1} (+1: up), of a shape that broadcasts with ``pan``.

    Returns:
        Integer actions ``3 (pan + 1) + (tilt + 1)`` in 0..8.
    """
    return 3 * (np.asarray(pan) + 1) + (np.asarray(tilt) + 1)


def rp_scales(cfg: Config) -> np.ndarray:
    """Divisors of (yaw, pitch, distance): the half FoVs (rad) and max_range. A target inside the
    frustum has |yaw|, |pitch| features < 1; the distance feature is 3D distance / max_range
    (up to `max_covered_distance_feature` for a covered target).

    Args:
        cfg: The config; its ``fovx_deg``, ``fovy_deg`` and ``max_range``.

    Returns:
        (3,) float64: hfov / 2 and vfov / 2 in radians, max_range in metres.
    """
    hx, hy = cfg.half_fov
    return np.array([hx, hy, cfg.max_range])


def max_covered_distance_feature(cfg: Config) -> float:
    """The largest distance feature a covered target can have.

    Args:
        cfg: The config; its ``range_metric``, ``max_range``, ``camera_height`` and
            ``target_height``.

    Returns:
        1.0 for ``range_metric: euclidean``; else ``sqrt(max_range^2 + dh^2) / max_range``, dh
            the camera height above the target centre.
    """
    if cfg.range_metric == "euclidean":
        return 1.0
    dh = cfg.camera_height - cfg.target_height / 2
    return math.hypot(cfg.max_range, dh) / cfg.max_range


def rp_bounds(cfg: Config) -> tuple[np.ndarray, np.ndarray]:
    """Bounds of one encoded rp triple (float32).

    Args:
        cfg: The config; its field of view, ``max_range``, ``arena_size`` and ``camera_height``.

    Returns:
        Two (3,) float32 arrays, low and high: the angle features within +-pi over the half
            FoVs, the distance feature in [0, d] with
            d = sqrt(2 arena_size^2 + camera_height^2) / max_range + 1.
    """
    sx, sy, sd = rp_scales(cfg)
    s = cfg.arena_size
    max_dist = math.sqrt(2 * s * s + cfg.camera_height ** 2) / sd + 1.0
    high = np.array([math.pi / sx, math.pi / sy, max_dist], dtype=np.float32)
    low = np.array([-math.pi / sx, -math.pi / sy, 0.0], dtype=np.float32)
    return low, high


@functools.lru_cache(maxsize=64)
def _scales(cfg: Config) -> tuple[float, float, float]:
    return tuple(float(v) for v in rp_scales(cfg))


def encode_rp(cfg: Config, obs) -> np.ndarray:
    """(..., n, m, 3) float32 features of a geometry's relative positions.

    Args:
        cfg: The config; its `rp_scales` divide the values (cached per config).
        obs: A geometry with ``yaw``, ``pitch`` (radians) and ``dist`` (metres), (..., n, m) each:
            NumPy arrays, or torch tensors.

    Returns:
        Float32 features (..., n, m, 3), yaw / (hfov / 2), pitch / (vfov / 2) and
            dist / max_range: a NumPy array, or for tensors a float32 tensor on their device.
    """
    sx, sy, sd = _scales(cfg)
    if type(obs.yaw) is not np.ndarray and type(obs.yaw).__module__.startswith("torch"):
        import torch

        return torch.stack([obs.yaw / sx, obs.pitch / sy, obs.dist / sd], dim=-1).float()
    rp = np.empty(obs.yaw.shape + (3,), dtype=np.float32)
    rp[..., 0] = obs.yaw / sx
    rp[..., 1] = obs.pitch / sy
    rp[..., 2] = obs.dist / sd
    return rp


def entity_features(rp: np.ndarray, cam_pos: np.ndarray, target_pos: np.ndarray,
                    seen: np.ndarray) -> np.ndarray:
    """(n, m, 7) float32 features of every (camera, target) pair (`ENTITY_FEATURES`): ``rp``,
    the unit vector from the target to the camera in the world frame, and the pair's presence;
    zeros where ``seen`` is False.

    Args:
        rp: (n, m, 3) encoded relative positions (`encode_rp`).
        cam_pos: (n, 3) camera positions in metres (world frame).
        target_pos: (m, 3) target positions in metres.
        seen: (n, m) bool: the camera and the target are both present.

    Returns:
        (n, m, 7) float32 features.
    """
    d = np.asarray(cam_pos, dtype=np.float64)[:, None, :] - np.asarray(target_pos)[None, :, :]
    norm = np.linalg.norm(d, axis=-1, keepdims=True)
    u = np.divide(d, norm, out=np.zeros_like(d), where=norm > 0)
    out = np.concatenate([rp, u.astype(np.float32), np.ones(rp.shape[:-1] + (1,), np.float32)],
                         axis=-1)
    out[~np.asarray(seen, dtype=bool)] = 0.0
    return out


def entity_bounds(cfg: Config) -> tuple[np.ndarray, np.ndarray]:
    """Bounds of one pair's `entity_features` (float32): `rp_bounds`, then [-1, 1] for the unit
    vector and [0, 1] for the presence.

    Args:
        cfg: The config.

    Returns:
        Two (7,) float32 arrays, low and high.
    """
    low, high = rp_bounds(cfg)
    return (np.concatenate([low, [-1.0, -1.0, -1.0, 0.0]]).astype(np.float32),
            np.concatenate([high, [1.0, 1.0, 1.0, 1.0]]).astype(np.float32))


def check_action(action, where: str = "action") -> int:
    """An action must be an integer in 0..8 (Python or NumPy int, or a 0-d integer array).

    Args:
        action: The action to check.
        where: What the action is, named in errors (e.g. ``"action of cam0"``).

    Returns:
        The action as a Python int.

    Raises:
        ArgumentTypeError: ``action`` is not an integer (a bool counts as none); a UsageError
            and a TypeError.
        UsageError: ``action`` lies outside 0..8 (a ValueError).
    """
    if type(action) is int and 0 <= action < N_ACTIONS:  # fast path
        return action
    if isinstance(action, np.ndarray) and action.ndim == 0:
        action = action[()]
    if isinstance(action, (bool, np.bool_)) or not isinstance(action, numbers.Integral):
        raise wrong_type("step", where, action, f"an integer in 0..{N_ACTIONS - 1} (the action "
                         f"space Discrete({N_ACTIONS}))")
    a = int(action)
    if not 0 <= a < N_ACTIONS:
        raise UsageError(f"{where}={a} is outside 0..{N_ACTIONS - 1} "
                         "(a = 3 * (pan + 1) + (tilt + 1), pan/tilt in {-1, 0, 1})")
    return a


def check_action_array(actions, n: int, where: str = "actions") -> np.ndarray:
    """(n,) integer actions in 0..8 as an int64 array; TypeError / ValueError naming ``where``.

    A handful of array operations, cheap enough for every step of a vectorised trainer.

    Args:
        actions: One action per camera (an array or a sequence).
        n: The number of cameras: ``actions`` must have shape (n,).
        where: What the actions are, named in errors.

    Returns:
        (n,) int64 array of the actions (``actions`` itself where it already is one).

    Raises:
        UsageError: Another shape, or an action outside 0..8 (a ValueError).
        ArgumentTypeError: A dtype that is not an integer one (a UsageError and a TypeError).
    """
    a = np.asarray(actions)
    if a.shape != (n,):
        if a.dtype.kind in "OUSV":  # None, a dict, a string: not numbers at all
            raise wrong_type("step", where, actions, f"an array of shape ({n},) of integers in "
                             f"0..{N_ACTIONS - 1} (the action space MultiDiscrete([9] * {n}))")
        raise UsageError(f"{where} must have shape ({n},), one action per camera, got "
                         f"{a.shape} ({type(actions).__name__})")
    if a.dtype.kind not in "iu":
        raise wrong_type("step", where, actions, f"integers in 0..{N_ACTIONS - 1}, not dtype "
                         f"{a.dtype}")
    if n and (a.min() < 0 or a.max() >= N_ACTIONS):
        bad = a[(a < 0) | (a >= N_ACTIONS)]
        raise UsageError(f"{where} hold {bad.tolist()}, outside 0..{N_ACTIONS - 1} "
                         "(a = 3 * (pan + 1) + (tilt + 1), pan/tilt in {-1, 0, 1})")
    return a.astype(np.int64, copy=False)
