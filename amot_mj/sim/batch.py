"""`Simulation.step` and `Simulation.observe` for E simulations at once.

A vectorised trainer holds E copies of one arena (same config, cameras and targets). Stepping
them one by one spends most of the time in NumPy calls on tiny arrays (the setpoint grid, the
target walk, the geometry); here the functions of `amot_mj.sim.core` run once over (E, n) /
(E, m) arrays (the same functions `Simulation` runs for one copy), and only what must touch each
copy's MuJoCo data stays in a loop (setpoints, targets, ``mj_step`` with the substeps, the
kinematics, reading the camera frames), through each copy's public methods.

The numbers are the ones the copies' own `Simulation.step` / `observe` compute: the same
functions on the same float64 values, and a target that reaches its waypoint draws the next one
from its copy's generator, in the same order (tested bit for bit).
"""

from __future__ import annotations

from collections.abc import Sequence

import mujoco
import numpy as np

from amot_mj.sim.core import (
    Observation,
    clip_setpoints,
    observe_state,
    redraw_waypoints,
    walk_targets,
)
from amot_mj.sim.simulation import Simulation

__all__ = ["SimBatch", "split", "step_physics"]


class SimBatch:
    """E simulations of one arena, stepped and observed together (each stays usable alone)."""

    def __init__(self, sims: Sequence[Simulation]):
        if not sims:
            raise ValueError("SimBatch needs at least one simulation")
        first = sims[0]
        for s in sims:
            if (s.cfg != first.cfg or s.n != first.n or s.m != first.m
                    or not np.array_equal(s.cam_ids, first.cam_ids)):
                raise ValueError("SimBatch's simulations must share one config, cameras and "
                                 "targets (copies of one arena)")
        self.sims = list(sims)
        self.cfg = first.cfg
        E, n, m = len(sims), first.n, first.m
        self._xpos = np.empty((E, n, 3))
        self._xmat = np.empty((E, n, 9))
        self._pos = np.empty((E, m, 3))
        self._occluded = bool(len(first.occluder_geom_ids))
        self._steps, self._lo, self._hi = first.action_steps, first.grid_lo, first.grid_hi
        self._step_rad = first.step_rad
        self._warnings = [s.warning_counts for s in self.sims]  # live views
        self._draw = [s.draw_waypoints for s in self.sims]

    def step(self, actions: np.ndarray) -> np.ndarray:
        """(E, n) validated integer actions -> (E, n) axes moved, as each copy's `Simulation.step`."""
        sims = self.sims
        grid = np.stack([s.grid_idx for s in sims])  # (E, n, 2)
        new, moved = clip_setpoints(grid, self._steps[actions], self._lo, self._hi)
        ctrl = new.reshape(len(sims), -1) * self._step_rad
        way = [s.waypoints for s in sims]
        xy, arrived = walk_targets(np.stack([s.target_pos[:, :2] for s in sims]), np.stack(way),
                                   self.cfg.target_speed)
        if arrived.any():
            redraw_waypoints(way, arrived, lambda i, k: self._draw[i](i, k))
        for i, s in enumerate(sims):
            s.set_setpoints(new[i], ctrl[i])
            s.set_target_xy(xy[i])
        # in this thread: a helper thread for half the copies loses here (scripts/bench.py
        # --threads; docs/benchmarks.md, "Threads")
        step_physics(sims)
        if np.concatenate(self._warnings).any():  # one check for all copies
            for s in sims:
                s.check_stable()
        for s in sims:
            s.t += 1
        return moved

    def observe(self) -> Observation:
        """Every copy's `Simulation.observe`, as one batched Observation ((E, n, m) arrays,
        metrics (E,) arrays); `split` gives the copies' own."""
        for i, s in enumerate(self.sims):
            self._xpos[i] = s.cam_xpos
            self._xmat[i] = s.cam_xmat
            self._pos[i] = s.target_pos
        visible = (np.stack([s.line_of_sight() for s in self.sims]) if self._occluded else None)
        return observe_state(self.cfg, self._xpos, self._xmat, self._pos, visible)


def step_physics(sims) -> None:
    """``mj_step`` with the substeps, then the kinematics of the final state (as
    `Simulation.step`), for each simulation in turn."""
    for s in sims:
        mujoco.mj_step(s.model, s.data, nstep=s.cfg.substeps)
        mujoco.mj_kinematics(s.model, s.data)
        mujoco.mj_camlight(s.model, s.data)


def split(g: Observation, i: int) -> Observation:
    """Copy i's Observation from a batched one (array views, its metrics as floats)."""
    return Observation(g.yaw[i], g.pitch[i], g.dist[i], g.covered[i], g.tri[i],
                       {k: float(v[i]) for k, v in g.metrics.items()})
