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
    """The array module of ``arrays``: torch where any is a torch tensor, NumPy otherwise.

    Args:
        *arrays: Arrays or tensors; anything that is not a torch tensor counts as NumPy.

    Returns:
        The module ``torch`` or ``numpy``.
    """
    for a in arrays:
        if type(a) is not np.ndarray and type(a).__module__.startswith("torch"):  # hot path
            import torch

            return torch
    return np


def einsum(xp, spec: str, *operands):
    """``xp.einsum(spec, *operands)``. For NumPy, the C core that ``np.einsum`` calls when it is
    not asked to optimise: the very same computation, without the Python dispatch around it,
    which costs about as much as the contraction itself on these small arrays (the sensing runs
    five contractions a step).

    Args:
        xp: The array module of the operands (``numpy`` or ``torch``, as `namespace` gives it).
        spec: The subscripts, e.g. ``"...k,...k->..."``.
        *operands: The arrays (or tensors) to contract.

    Returns:
        The contraction, an array of ``xp``.
    """
    return _c_einsum(spec, *operands) if xp is np else xp.einsum(spec, *operands)


def clip(xp, a, lo, hi):
    """``xp.clip(a, lo, hi)``; for NumPy the ufunc that ``np.clip`` calls, without its Python
    layers.

    Args:
        xp: The array module of ``a`` (``numpy`` or ``torch``).
        a: The array (or tensor) to clip.
        lo: The lower bound: a number, or an array that broadcasts with ``a``.
        hi: The upper bound: a number, or an array that broadcasts with ``a``.

    Returns:
        A new array of ``xp``: ``a`` with every value limited to [lo, hi].
    """
    return _umath.clip(a, lo, hi) if xp is np else xp.clip(a, lo, hi)


def camera_frame_offsets(cam_xpos: np.ndarray, cam_xmat: np.ndarray, targets: np.ndarray) -> np.ndarray:
    """Targets in each camera's frame: (..., n, 3), (..., n, 9 | 3, 3), (..., m, 3) ->
    (..., n, m, 3).

    Args:
        cam_xpos: (..., n, 3) camera positions in metres (MuJoCo's ``cam_xpos``).
        cam_xmat: (..., n, 9) or (..., n, 3, 3) camera rotations, local to world (MuJoCo's
            row-major ``cam_xmat``).
        targets: (..., m, 3) target positions in metres.

    Returns:
        (..., n, m, 3) offsets ``R_i^T (p_j - x_i)`` in metres, in camera i's frame (+x
            image-right, +y image-up, -z along the optical axis).
    """
    xp = namespace(cam_xpos, cam_xmat, targets)
    if xp is np:
        cam_xmat = np.asarray(cam_xmat, dtype=np.float64)
    rot = cam_xmat.reshape(*cam_xmat.shape[:-1], 3, 3) if cam_xmat.shape[-1] == 9 else cam_xmat
    delta = targets[..., None, :, :] - cam_xpos[..., :, None, :]  # (..., n, m, 3) world
    # c[..., i, j, k] = sum_l R[..., i, l, k] * delta[..., i, j, l]  (R^T delta)
    return einsum(xp, "...ilk,...ijl->...ijk", rot, delta)


def relative_angles(cam_xpos: np.ndarray, cam_xmat: np.ndarray, targets: np.ndarray):
    """Relative yaw, pitch (radians) and 3D distance of every target to every camera.

    Args:
        cam_xpos: (..., n, 3) camera positions in metres.
        cam_xmat: (..., n, 9) or (..., n, 3, 3) camera rotations, local to world.
        targets: (..., m, 3) target positions in metres.

    Returns:
        Three arrays of shape (..., n, m), yaw, pitch and dist: the angles in radians, both 0 on
            the optical axis (yaw > 0 is image-right, pitch > 0 is image-up), and the 3D distance
            in metres.
    """
    xp = namespace(cam_xpos, cam_xmat, targets)
    c = camera_frame_offsets(cam_xpos, cam_xmat, targets)
    yaw = xp.arctan2(c[..., 0], -c[..., 2])
    pitch = xp.arctan2(c[..., 1], -c[..., 2])
    dist = xp.sqrt(einsum(xp, "...k,...k->...", c, c))
    return yaw, pitch, dist


def viewing_range(cam_xpos: np.ndarray, targets: np.ndarray, metric: str = "ground") -> np.ndarray:
    """Distance used for the range limit, (..., n, m): horizontal ("ground") or "euclidean".

    Args:
        cam_xpos: (..., n, 3) camera positions in metres.
        targets: (..., m, 3) target positions in metres.
        metric: ``"ground"`` (the distance in x and y only) or ``"euclidean"`` (in 3D); the
            config's ``range_metric``.

    Returns:
        (..., n, m) distances in metres.

    Raises:
        ValueError: ``metric`` is neither ``"ground"`` nor ``"euclidean"``.
    """
    delta = targets[..., None, :, :] - cam_xpos[..., :, None, :]
    if metric == "ground":
        delta = delta[..., :2]
    elif metric != "euclidean":
        raise ValueError(f"range metric {metric!r} is not 'ground' or 'euclidean'")
    xp = namespace(cam_xpos, targets)
    return xp.sqrt(einsum(xp, "...k,...k->...", delta, delta))


def coverage_matrix(yaw, pitch, reach, half_fov_x: float, half_fov_y: float, max_range: float):
    """covered_ij = |yaw| < hfov/2 and |pitch| < vfov/2 and reach <= max_range (bool, (..., n, m)).

    The strict inequalities also exclude targets behind the camera (|yaw| > pi/2 there).

    Args:
        yaw: (..., n, m) relative yaw in radians (`relative_angles`).
        pitch: (..., n, m) relative pitch in radians.
        reach: (..., n, m) viewing distance in metres (`viewing_range`).
        half_fov_x: The horizontal half field of view, hfov/2, in radians.
        half_fov_y: The vertical half field of view, vfov/2, in radians.
        max_range: The largest viewing distance in metres.

    Returns:
        (..., n, m) bool: whether camera i covers target j.
    """
    xp = namespace(yaw)
    return (xp.abs(yaw) < half_fov_x) & (xp.abs(pitch) < half_fov_y) & (reach <= max_range)


def triangulation_angles(cam_xpos: np.ndarray, targets: np.ndarray) -> np.ndarray:
    """Angle at p_j between x_a - p_j and x_b - p_j, (..., n, n, m) radians (0 on the diagonal).

    Args:
        cam_xpos: (..., n, 3) camera positions x_a in metres.
        targets: (..., m, 3) target positions p_j in metres.

    Returns:
        (..., n, n, m) angles in [0, pi] radians, symmetric in the two camera axes.
    """
    xp = namespace(cam_xpos, targets)
    v = cam_xpos[..., :, None, :] - targets[..., None, :, :]  # (..., n, m, 3)
    v = v / xp.sqrt(einsum(xp, "...k,...k->...", v, v))[..., None]
    cos = einsum(xp, "...amk,...bmk->...abm", v, v)
    return xp.arccos(clip(xp, cos, -1.0, 1.0))


def best_triangulation(covered: np.ndarray, tri: np.ndarray) -> np.ndarray:
    """theta_j: the largest triangulation angle over pairs of cameras that both cover j.

    Args:
        covered: (..., n, m) bool coverage matrix (`coverage_matrix`).
        tri: (..., n, n, m) triangulation angles in radians (`triangulation_angles`).

    Returns:
        (..., m) theta_j in radians; 0 where fewer than two cameras cover j.
    """
    xp = namespace(tri)
    both = covered[..., :, None, :] & covered[..., None, :, :]
    best = xp.where(both, tri, 0.0)
    # np.maximum.reduce: what ndarray.max calls, without its Python layer
    return np.maximum.reduce(best, axis=(-3, -2)) if xp is np else best.amax(dim=(-3, -2))


def target_scores(covered: np.ndarray, tri: np.ndarray) -> np.ndarray:
    """s_j = I_j * min(theta_j, 90 deg) / 90 deg, (..., m) in [0, 1] (eq. 2 as docs/design.md,
    "Coverage and VDM2C", reads it).

    Args:
        covered: (..., n, m) bool coverage matrix; I_j is 1 where two or more cameras cover j.
        tri: (..., n, n, m) triangulation angles in radians.

    Returns:
        (..., m) scores s_j in [0, 1]; 0 where fewer than two cameras cover j.
    """
    xp = namespace(tri)
    theta = best_triangulation(covered, tri)
    two = covered.sum(axis=-2) >= 2
    capped = np.minimum(theta, np.pi / 2) if xp is np else theta.clamp(max=np.pi / 2)
    return xp.where(two, capped / (np.pi / 2), 0.0)


def vdm2c(covered: np.ndarray, tri: np.ndarray, count=None) -> np.ndarray:
    """VDM2C = mean_j s_j, (...,) in [0, 1].

    Args:
        covered: (..., n, m) bool coverage matrix.
        tri: (..., n, n, m) triangulation angles in radians.
        count: (...,) the number of targets present where a world has fewer than m (the absent
            ones are covered by nobody); None: m.

    Returns:
        (...,) VDM2C in [0, 1]: the sum of `target_scores` over j divided by ``count``.
    """
    return target_scores(covered, tri).sum(axis=-1) / (covered.shape[-1] if count is None else count)


def m2c_share(covered: np.ndarray, tri: np.ndarray, count=None) -> np.ndarray:
    """M2C = mean_j I_j: the share of targets covered by two or more cameras, (...,).

    Args:
        covered: (..., n, m) bool coverage matrix.
        tri: (..., n, n, m) triangulation angles; unused (every step metric of
            `amot_mj.metrics` takes the same arguments).
        count: (...,) the number of targets present where a world has fewer than m; None: m.

    Returns:
        (...,) M2C in [0, 1]: targets covered by two or more cameras divided by ``count``.
    """
    return (covered.sum(axis=-2) >= 2).sum(axis=-1) / (covered.shape[-1] if count is None else count)


def coverage_share(covered: np.ndarray, tri: np.ndarray, count=None) -> np.ndarray:
    """The share of targets covered by at least one camera, (...,).

    Args:
        covered: (..., n, m) bool coverage matrix.
        tri: (..., n, n, m) triangulation angles; unused (every step metric of
            `amot_mj.metrics` takes the same arguments).
        count: (...,) the number of targets present where a world has fewer than m; None: m.

    Returns:
        (...,) share in [0, 1]: targets covered by one camera or more divided by ``count``.
    """
    return (covered.sum(axis=-2) >= 1).sum(axis=-1) / (covered.shape[-1] if count is None else count)


def angle_reward(angle, alpha_max):
    """Eq. 4 / 5: 1 - |a| / a_max inside the half field of view, -1 outside.

    Args:
        angle: Relative angles a in radians: an array (NumPy or torch), or one Python float, for
            which the same IEEE operations run on the scalar, so the same bits, without an
            array's overhead (an executor's reward over its k targets).
        alpha_max: a_max in radians: a float, or for an array ``angle`` an array that broadcasts
            with it.

    Returns:
        1 - |a| / a_max where |a| < a_max, else -1: a float for a float ``angle``, else an array
            of ``angle``'s module.
    """
    if type(angle) is float:
        a = abs(angle)
        return 1.0 - a / alpha_max if a < alpha_max else -1.0
    xp = namespace(angle)
    a = xp.abs(angle)
    return xp.where(a < alpha_max, 1.0 - a / alpha_max, -1.0)
