"""Pure array geometry and metrics (docs/design.md, "Units and geometry" and "Coverage and VDM2C").

No environment state: every function takes arrays and returns arrays, vectorised over cameras x
targets (and any leading batch dimensions where noted). Angles are in radians.

Conventions (MuJoCo): a camera looks along its frame's -z, +x is image-right, +y image-up. For
camera i at `cam_xpos[i]` with rotation `cam_xmat[i]` (local -> world) and target j at `p[j]`,
``c = R_i^T (p_j - x_i)``, ``yaw = atan2(c_x, -c_z)``, ``pitch = atan2(c_y, -c_z)``.

Every function also runs on torch tensors (the MuJoCo Warp backend senses through the same lines
on the device): `namespace` picks the array module from the arguments, and only functions that
NumPy and torch share, with the same signature, are used.
"""

from __future__ import annotations

import numpy as np

try:  # NumPy 2
    from numpy._core import umath as _umath
    from numpy._core.multiarray import c_einsum as _c_einsum
except ImportError:  # NumPy 1.x
    from numpy.core import umath as _umath
    from numpy.core.multiarray import c_einsum as _c_einsum


def namespace(*arrays):
    """The array module of ``arrays``: torch where any is a torch tensor, NumPy otherwise."""
    for a in arrays:
        if type(a) is not np.ndarray and type(a).__module__.startswith("torch"):  # hot path
            import torch

            return torch
    return np


def einsum(xp, spec: str, *operands):
    """``xp.einsum(spec, *operands)``. For NumPy, the C core that ``np.einsum`` calls when it is
    not asked to optimise: the very same computation, without the Python dispatch around it,
    which costs about as much as the contraction itself on these small arrays (the sensing runs
    five contractions a step)."""
    return _c_einsum(spec, *operands) if xp is np else xp.einsum(spec, *operands)


def clip(xp, a, lo, hi):
    """``xp.clip(a, lo, hi)``; for NumPy the ufunc that ``np.clip`` calls, without its Python
    layers."""
    return _umath.clip(a, lo, hi) if xp is np else xp.clip(a, lo, hi)


def camera_frame_offsets(cam_xpos: np.ndarray, cam_xmat: np.ndarray, targets: np.ndarray) -> np.ndarray:
    """Targets in each camera's frame: (..., n, 3), (..., n, 9 | 3, 3), (..., m, 3) -> (..., n, m, 3)."""
    xp = namespace(cam_xpos, cam_xmat, targets)
    if xp is np:
        cam_xmat = np.asarray(cam_xmat, dtype=np.float64)
    rot = cam_xmat.reshape(*cam_xmat.shape[:-1], 3, 3) if cam_xmat.shape[-1] == 9 else cam_xmat
    delta = targets[..., None, :, :] - cam_xpos[..., :, None, :]  # (..., n, m, 3) world
    # c[..., i, j, k] = sum_l R[..., i, l, k] * delta[..., i, j, l]  (R^T delta)
    return einsum(xp, "...ilk,...ijl->...ijk", rot, delta)


def relative_angles(cam_xpos: np.ndarray, cam_xmat: np.ndarray, targets: np.ndarray):
    """Relative yaw, pitch (radians) and 3D distance of every target to every camera.

    Returns three arrays of shape (..., n, m). Both angles are 0 on the optical axis; yaw > 0 is
    image-right, pitch > 0 is image-up.
    """
    xp = namespace(cam_xpos, cam_xmat, targets)
    c = camera_frame_offsets(cam_xpos, cam_xmat, targets)
    yaw = xp.arctan2(c[..., 0], -c[..., 2])
    pitch = xp.arctan2(c[..., 1], -c[..., 2])
    dist = xp.sqrt(einsum(xp, "...k,...k->...", c, c))
    return yaw, pitch, dist


def viewing_range(cam_xpos: np.ndarray, targets: np.ndarray, metric: str = "ground") -> np.ndarray:
    """Distance used for the range limit, (..., n, m): horizontal ("ground") or "euclidean"."""
    delta = targets[..., None, :, :] - cam_xpos[..., :, None, :]
    if metric == "ground":
        delta = delta[..., :2]
    elif metric != "euclidean":
        raise ValueError(f"range metric {metric!r} is not 'ground' or 'euclidean'")
    xp = namespace(cam_xpos, targets)
    return xp.sqrt(einsum(xp, "...k,...k->...", delta, delta))


def coverage_matrix(yaw, pitch, reach, half_fov_x: float, half_fov_y: float, max_range: float):
    """covered_ij = |yaw| < hfov/2 and |pitch| < vfov/2 and reach <= max_range (bool, (..., n, m));
    ``reach`` is the viewing distance (`viewing_range`).

    The strict inequalities also exclude targets behind the camera (|yaw| > pi/2 there).
    """
    xp = namespace(yaw)
    return (xp.abs(yaw) < half_fov_x) & (xp.abs(pitch) < half_fov_y) & (reach <= max_range)


def triangulation_angles(cam_xpos: np.ndarray, targets: np.ndarray) -> np.ndarray:
    """Angle at p_j between x_a - p_j and x_b - p_j, (..., n, n, m) radians (0 on the diagonal)."""
    xp = namespace(cam_xpos, targets)
    v = cam_xpos[..., :, None, :] - targets[..., None, :, :]  # (..., n, m, 3)
    v = v / xp.sqrt(einsum(xp, "...k,...k->...", v, v))[..., None]
    cos = einsum(xp, "...amk,...bmk->...abm", v, v)
    return xp.arccos(clip(xp, cos, -1.0, 1.0))


def best_triangulation(covered: np.ndarray, tri: np.ndarray) -> np.ndarray:
    """theta_j: the largest triangulation angle over pairs of cameras that both cover j.

    covered (..., n, m) bool, tri (..., n, n, m) -> (..., m); 0 where fewer than two cameras cover j.
    """
    xp = namespace(tri)
    both = covered[..., :, None, :] & covered[..., None, :, :]
    best = xp.where(both, tri, 0.0)
    # np.maximum.reduce: what ndarray.max calls, without its Python layer
    return np.maximum.reduce(best, axis=(-3, -2)) if xp is np else best.amax(dim=(-3, -2))


def target_scores(covered: np.ndarray, tri: np.ndarray) -> np.ndarray:
    """s_j = I_j * min(theta_j, 90 deg) / 90 deg, (..., m) in [0, 1] (eq. 2 as docs/design.md, "Coverage and VDM2C", reads it)."""
    xp = namespace(tri)
    theta = best_triangulation(covered, tri)
    two = covered.sum(axis=-2) >= 2
    capped = np.minimum(theta, np.pi / 2) if xp is np else theta.clamp(max=np.pi / 2)
    return xp.where(two, capped / (np.pi / 2), 0.0)


def vdm2c(covered: np.ndarray, tri: np.ndarray, count=None) -> np.ndarray:
    """VDM2C = mean_j s_j, (...,) in [0, 1]. ``count`` (...,): the number of targets present
    where a world has fewer than m (the absent ones are covered by nobody); default m."""
    return target_scores(covered, tri).sum(axis=-1) / (covered.shape[-1] if count is None else count)


def m2c_share(covered: np.ndarray, tri: np.ndarray, count=None) -> np.ndarray:
    """M2C = mean_j I_j: the share of targets covered by two or more cameras, (...,)."""
    return (covered.sum(axis=-2) >= 2).sum(axis=-1) / (covered.shape[-1] if count is None else count)


def coverage_share(covered: np.ndarray, tri: np.ndarray, count=None) -> np.ndarray:
    """The share of targets covered by at least one camera, (...,)."""
    return (covered.sum(axis=-2) >= 1).sum(axis=-1) / (covered.shape[-1] if count is None else count)


def angle_reward(angle, alpha_max):
    """Eq. 4 / 5: 1 - |a| / a_max inside the half field of view, -1 outside.

    ``angle``: an array (NumPy or torch; ``alpha_max`` a float or an array that broadcasts), or
    one Python float (``alpha_max`` a float): the same IEEE operations on the scalar, so the
    same bits, without an array's overhead (an executor's reward over its k targets)."""
    if type(angle) is float:
        a = abs(angle)
        return 1.0 - a / alpha_max if a < alpha_max else -1.0
    xp = namespace(angle)
    a = xp.abs(angle)
    return xp.where(a < alpha_max, 1.0 - a / alpha_max, -1.0)
