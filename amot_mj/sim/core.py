"""The simulation's arithmetic, written once: the setpoint grid, the target walk and the sensing.

Every function works on arrays with any leading batch dimensions: `amot_mj.sim.world.World` runs
them over its world axis ((E, n, 2) setpoints, (E, m, 2) targets), so one world and many run the
same lines on the same float64 values, and their numbers agree bit for bit. The setpoint and walk
functions take an array namespace ``xp`` (NumPy by default; anything with NumPy's ``minimum``,
``maximum``, ``sqrt``, ``einsum`` and ``where``, such as torch, works) and use only methods that
NumPy arrays and torch tensors share. MuJoCo itself (the servos, ``mj_step``, the camera frames)
stays with the callers; so does every random draw (each copy's own generator).
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass

import numpy as np

from amot_mj import geometry, metrics
from amot_mj.config import Config

__all__ = ["Geometry", "any_true", "clip_setpoints", "coverage", "observe_state", "redraw_waypoints",
           "walk_targets"]


@dataclass(frozen=True)
class Geometry:
    """What the cameras see at one instant: relative angles (rad), distances, coverage and
    triangulation angles, with any leading world axes (shapes below for one world)."""

    yaw: np.ndarray  # (n, m)
    pitch: np.ndarray  # (n, m)
    dist: np.ndarray  # (n, m) 3D distance
    covered: np.ndarray  # (n, m) bool
    tri: np.ndarray  # (n, n, m) triangulation angles
    metrics: dict  # vdm2c, m2c, coverage (floats; (E,) arrays with a world axis)

    def world(self, k: int) -> Geometry:
        """World k's Geometry from one with a world axis (array views, its metrics as floats).

        Args:
            k: The world's index on the leading axis.

        Returns:
            World k's Geometry, without the world axis.
        """
        return Geometry(self.yaw[k], self.pitch[k], self.dist[k], self.covered[k], self.tri[k],
                        {name: float(v[k]) for name, v in self.metrics.items()})


def any_true(a, xp=np) -> bool:
    """Whether any element of the bool array ``a`` is true (for NumPy without ``ndarray.any``'s
    Python layer: this runs twice a control step).

    Args:
        a: A bool array of any shape (NumPy, or a tensor of ``xp``).
        xp: The array namespace of ``a``; NumPy reduces with ``np.logical_or``, anything else
            calls ``a.any()``.

    Returns:
        True when at least one element is true.
    """
    return bool(np.logical_or.reduce(a, axis=None)) if xp is np else bool(a.any())


# ---- control: the setpoint grid ------------------------------------------------------------

def clip_setpoints(grid, steps, lo, hi, xp=np):
    """One action's step on the setpoint grid: ``grid + steps`` clipped to [lo, hi] per axis.

    Args:
        grid: (..., n, 2) integer grid indices (pan, tilt), the current setpoints.
        steps: (..., n, 2) integer steps on the grid, one action's per camera and axis.
        lo: (2,) the lowest (pan, tilt) grid index, the joint limits on the grid.
        hi: (2,) the highest (pan, tilt) grid index.
        xp: The array namespace (NumPy, or one with ``minimum`` and ``maximum`` such as torch).

    Returns:
        The new grid (..., n, 2) and the number of axes whose setpoint moved, (..., n).
    """
    if xp is np:  # np.clip's ufunc and np.add.reduce (ndarray.sum's), without Python layers
        new = geometry.clip(np, grid + steps, lo, hi)
        return new, np.add.reduce(new != grid, axis=-1)
    new = xp.minimum(xp.maximum(grid + steps, lo), hi)
    return new, (new != grid).sum(axis=-1)


# ---- the target walk -----------------------------------------------------------------------

def walk_targets(pos, waypoints, speed: float, xp=np):
    """Each target walks ``speed`` toward its waypoint; within ``speed`` of it, it stops there.

    Args:
        pos: (..., m, 2) the targets' ground positions (m).
        waypoints: (..., m, 2) their waypoints' ground positions (m).
        speed: The distance one step walks, in metres (> 0).
        xp: The array namespace (NumPy, or one with ``sqrt``, ``einsum`` and ``where``).

    Returns:
        The new positions (..., m, 2) and ``arrived`` (..., m) bool: the targets that reached
        their waypoint this step (they need a new one, `redraw_waypoints`), or None where none
        did (the usual step).
    """
    delta = waypoints - pos
    dist = xp.sqrt(geometry.einsum(xp, "...k,...k->...", delta, delta))
    if xp is np:  # the nearest distance decides (fmin: a NaN distance never arrives)
        none = not np.fmin.reduce(dist, axis=None, initial=np.inf) <= speed
    else:
        none = not bool((dist <= speed).any())
    if none:  # the usual step: nobody arrives, every dist > speed > 0
        return pos + delta * (speed / dist)[..., None], None
    arrived = dist <= speed
    step = delta * (speed / dist.clip(min=1e-12))[..., None]
    return xp.where(arrived[..., None], waypoints, pos + step), arrived


def redraw_waypoints(waypoints: Sequence[np.ndarray], arrived: np.ndarray,
                     draw: Callable[[int, int], np.ndarray]) -> None:
    """Give every target that arrived its next waypoint, in place.

    Only arrivals draw, in target order, so a copy's stream follows its walk whatever the other
    copies do.

    Args:
        waypoints: One (m, 2) array of ground waypoints per copy; ``waypoints[i]`` is copy i's,
            changed in place.
        arrived: (E, m) bool, the targets of each copy that reached their waypoint.
        draw: ``draw(i, k)`` returns copy i's next k waypoints (k, 2) from its own generator.
    """
    for i in np.flatnonzero(arrived.any(axis=-1)):
        waypoints[i][arrived[i]] = draw(int(i), int(arrived[i].sum()))


# ---- sensing -------------------------------------------------------------------------------

def coverage(cfg: Config, cam_xpos, cam_xmat, target_pos, visible=None):
    """The one coverage rule: (yaw, pitch, dist, covered), each (..., n, m), batched over any
    leading dimensions. Camera i covers target j when |yaw| < hfov/2, |pitch| < vfov/2, the
    viewing distance (``range_metric``) is at most ``max_range`` and, given ``visible``,
    nothing occludes the line between them.

    Args:
        cfg: The config: field of view, ``range_metric`` and ``max_range``.
        cam_xpos: (..., n, 3) camera positions in the world (m), MuJoCo's ``cam_xpos``.
        cam_xmat: (..., n, 9) or (..., n, 3, 3) camera orientations, MuJoCo's ``cam_xmat``.
        target_pos: (..., m, 3) target centres in the world (m).
        visible: (..., n, m) bool line of sight (`amot_mj.sim.host.line_of_sight`); None:
            nothing occludes.

    Returns:
        yaw and pitch (rad, 0 on the optical axis, + image-right / image-up), the 3D distance
        (m) and ``covered`` (bool), each (..., n, m).
    """
    yaw, pitch, dist = geometry.relative_angles(cam_xpos, cam_xmat, target_pos)
    reach = geometry.viewing_range(cam_xpos, target_pos, cfg.range_metric)
    hx, hy = cfg.half_fov
    covered = geometry.coverage_matrix(yaw, pitch, reach, hx, hy, cfg.max_range)
    if visible is not None:
        covered &= visible
    return yaw, pitch, dist, covered


def observe_state(cfg: Config, cam_xpos, cam_xmat, target_pos, visible=None,
                  present=None) -> Geometry:
    """The sensing core: the geometry and every step metric of the registry
    (`amot_mj.metrics`) from MuJoCo's camera frames and the target positions, batched over any
    leading dimensions (metrics are floats for one instant, arrays for a batch).

    Every environment and vector environment (through `amot_mj.sim.world.World.observe`), the
    replay, ExecutorEnv's coverable sets and the Oracle (`coverage`, for every grid pose at once)
    sense through it.

    Args:
        cfg: The config: field of view, ``range_metric`` and ``max_range``.
        cam_xpos: (..., n, 3) camera positions in the world (m), MuJoCo's ``cam_xpos``.
        cam_xmat: (..., n, 9) or (..., n, 3, 3) camera orientations, MuJoCo's ``cam_xmat``.
        target_pos: (..., m, 3) target centres in the world (m).
        visible: The visibility hook, (..., n, m) bool line of sight; None: nothing occludes.
        present: None (every camera senses, every target is there) or ``(cams (..., n),
            targets (..., m))`` bool: a camera that is absent or has failed covers nothing, an
            absent target is covered by nobody and the metrics average over the targets present.

    Returns:
        The `Geometry`: angles, distances, coverage, triangulation angles and the step metrics
        (floats for one instant, arrays for a batch).
    """
    yaw, pitch, dist, covered = coverage(cfg, cam_xpos, cam_xmat, target_pos, visible)
    tri = geometry.triangulation_angles(cam_xpos, target_pos)
    count = None
    if present is not None:
        cams, targets = present
        covered &= cams[..., :, None] & targets[..., None, :]
        count = targets.sum(axis=-1).clip(min=1)
    met = metrics.compute(covered, tri, count)
    if covered.ndim == 2:
        met = {k: float(v) for k, v in met.items()}
    return Geometry(yaw, pitch, dist, covered, tri, met)
