"""Scripted control below the environments: turning toward targets, and the scripted tracker.

`ScriptedExecutor` is the default executor of `amot_mj.envs.CoordinatorEnv`; the trained
executors (`amot_mj.policies.hierarchical.ExecutorBank`) share `select_assigned`.
"""

from __future__ import annotations

import numpy as np

from amot_mj.config import Config
from amot_mj.encoding import encode_actions, rp_scales

CENTRES = ("mean", "midrange")


def toward(yaw: np.ndarray, pitch: np.ndarray, mask: np.ndarray, deadband: float,
           centre: str = "mean"):
    """Directions (pan, tilt) in {-1, 0, 1} toward the centre yaw / pitch of the masked targets.

    Cameras whose mask is empty get (0, 0). Positive yaw (target right) needs a clockwise pan
    (-1); positive pitch (target up) a tilt up (+1).

    Args:
        yaw: (n, m) relative yaw of the targets in radians.
        pitch: (n, m) relative pitch of the targets in radians.
        mask: (n, m) bool: the targets each camera turns toward.
        deadband: Radians: an axis turns only where the centre lies further than this from the
            optical axis.
        centre: ``"mean"`` (the default: the mean of the targets' yaw and of their pitch) or
            ``"midrange"`` (the middle of their smallest enclosing yaw and pitch intervals, which
            keeps the outermost targets in view; README, "Executors that cover").

    Returns:
        Two (n,) int64 arrays, pan and tilt, in {-1, 0, 1}.

    Raises:
        ValueError: ``centre`` is not one of `CENTRES`.
    """
    cnt = mask.sum(axis=-1)
    if centre == "mean":
        safe = np.maximum(cnt, 1)
        my = (yaw * mask).sum(axis=-1) / safe
        mp = (pitch * mask).sum(axis=-1) / safe
    elif centre == "midrange":
        def mid(x):  # an empty row (hi -inf, lo +inf) gets 0
            hi, lo = np.where(mask, x, -np.inf).max(axis=-1), np.where(mask, x, np.inf).min(axis=-1)
            return (np.where(cnt > 0, hi, 0.0) + np.where(cnt > 0, lo, 0.0)) / 2

        my, mp = mid(yaw), mid(pitch)
    else:
        raise ValueError(f"centre={centre!r} is not one of {CENTRES}")
    pan = np.where(np.abs(my) > deadband, -np.sign(my), 0).astype(np.int64)
    tilt = np.where(np.abs(mp) > deadband, np.sign(mp), 0).astype(np.int64)
    has = cnt > 0
    return np.where(has, pan, 0), np.where(has, tilt, 0)


def select_assigned(rp: np.ndarray, assignment: np.ndarray, k_max: int) -> np.ndarray:
    """Keep at most ``k_max`` assigned targets per camera: the ones closest to its optical axis.

    Args:
        rp: (n, m, 3) encoded relative positions (`amot_mj.encoding.encode_rp`); the distance
            from the axis is ``hypot(yaw, pitch)`` of the features.
        assignment: (n, m) bool: the targets assigned to each camera.
        k_max: The most targets kept per camera.

    Returns:
        (n, m) bool with at most ``k_max`` per row (the assignment itself where no row has more;
            ties keep the lower target index).
    """
    assignment = np.asarray(assignment, dtype=bool)
    if assignment.sum(axis=-1).max(initial=0) <= k_max:
        return assignment
    off_axis = np.hypot(rp[..., 0], rp[..., 1])
    key = np.where(assignment, off_axis, np.inf)
    order = np.argsort(key, axis=-1, kind="stable")
    rank = np.empty_like(order)
    np.put_along_axis(rank, order, np.arange(order.shape[-1])[None].repeat(len(order), 0), -1)
    return assignment & (rank < k_max)


class ScriptedExecutor:
    """Turns each camera toward the centre (yaw / pitch) of its assigned targets, one 5-degree
    step per axis per control step, with a dead band of half a step. Implements ExecutorPolicy.

    Args:
        cfg: The config: ``step_deg`` sets the dead band (half a step), the fields of view
            scale the angle features back to radians, and ``max_executor_targets`` caps the
            targets per camera.
        centre: ``"mean"`` (the scripted tracker of the diagnostics and of CoordinatorEnv) or
            ``"midrange"`` (see `toward`).

    Raises:
        ValueError: ``centre`` is not one of `CENTRES`.
    """

    def __init__(self, cfg: Config, centre: str = "mean"):
        if centre not in CENTRES:
            raise ValueError(f"centre={centre!r} is not one of {CENTRES}")
        self.cfg, self.centre = cfg, centre
        self.scales = rp_scales(cfg)
        self.deadband = np.radians(cfg.step_deg) / 2

    def reset(self, seed: int | None = None) -> None:
        """Nothing to clear: the scripted executor has no state.

        Args:
            seed: Unused (nothing is random).
        """
        pass

    def act(self, rp: np.ndarray, assignment: np.ndarray) -> np.ndarray:
        """Actions (n,) in 0..8 that turn each camera toward its assigned targets.

        At most ``cfg.max_executor_targets`` targets per camera are kept (those nearest its optical
        axis, `select_assigned`).

        Args:
            rp: (n, m, 3) encoded relative positions (`amot_mj.encoding.encode_rp`).
            assignment: (n, m) bool: the targets assigned to each camera.

        Returns:
            (n,) int64 actions in 0..8.
        """
        mask = select_assigned(rp, assignment, self.cfg.max_executor_targets)
        pan, tilt = toward(rp[..., 0] * self.scales[0], rp[..., 1] * self.scales[1], mask,
                           self.deadband, self.centre)
        return encode_actions(pan, tilt)
