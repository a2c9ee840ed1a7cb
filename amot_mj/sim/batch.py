"""`Simulation.step` and `Simulation.observe` for E simulations at once.

A vectorised trainer holds E copies of one arena (same config, cameras and targets). Stepping
them one by one spends most of the time in NumPy calls on tiny arrays (the setpoint grid, the
target walk, the geometry); here those run once over (E, n) / (E, m) arrays, and only what must
touch each copy's MuJoCo data stays in a loop (setpoints, targets, ``mj_step`` with the
substeps, the kinematics, reading the camera frames).

The numbers are the ones the copies' own `Simulation.step` / `observe` compute: the same
elementwise operations on the same float64 values, and a target that reaches its waypoint draws
the next one from its copy's generator, in the same order (tested bit for bit).
"""

from __future__ import annotations

from collections.abc import Sequence

import mujoco
import numpy as np

from amot_mj.sim.simulation import Observation, Simulation, observe_state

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
        cfg = self.cfg
        self._margin = (cfg.waypoint_margin, cfg.arena_size - cfg.waypoint_margin)

    def step(self, actions: np.ndarray) -> np.ndarray:
        """(E, n) validated integer actions -> (E, n) axes moved, as each copy's `Simulation.step`."""
        sims, cfg = self.sims, self.cfg
        first = sims[0]
        grid = np.stack([s.grid_idx for s in sims])  # (E, n, 2)
        new = np.minimum(np.maximum(grid + first._delta[actions], first._lo), first._hi)
        moved = (new != grid).sum(axis=-1)
        ctrl = new.reshape(len(sims), -1) * first.step_rad
        # the target walk (Simulation._move_targets, every copy at once)
        pos = np.stack([s._mocap_pos[s.mocap_ids, :2] for s in sims])  # (E, m, 2)
        way = np.stack([s.waypoints for s in sims])
        delta = way - pos
        dist = np.sqrt(np.einsum("eij,eij->ei", delta, delta))
        speed = cfg.target_speed
        arrived = dist <= speed
        pos = np.where(arrived[..., None], way,
                       pos + delta * (speed / np.maximum(dist, 1e-12))[..., None])
        lo, hi = self._margin
        for i in np.flatnonzero(arrived.any(axis=1)):
            s = sims[i]
            s.waypoints[arrived[i]] = s._rng.uniform(lo, hi, size=(int(arrived[i].sum()), 2))
        ci = first._ctrl_idx
        for i, s in enumerate(sims):
            s.grid_idx = new[i]
            s._ctrl[ci] = ctrl[i]
            s._mocap_pos[s.mocap_ids, :2] = pos[i]
            s.t += 1
        # in this thread: a helper thread for half the copies loses here (scripts/bench.py
        # --threads; docs/benchmarks.md, "Threads")
        step_physics(sims)
        if np.concatenate([s._warnings for s in sims]).any():  # one check for all copies
            for s in sims:
                if s._warnings.any():
                    s.t -= 1  # the step that went wrong, as Simulation.step reports it
                    s._raise_unstable()
        return moved

    def observe(self) -> Observation:
        """Every copy's `Simulation.observe`, as one batched Observation ((E, n, m) arrays,
        metrics (E,) arrays); `split` gives the copies' own."""
        for i, s in enumerate(self.sims):
            self._xpos[i] = s._cam_xpos[s.cam_ids]
            self._xmat[i] = s._cam_xmat[s.cam_ids]
            self._pos[i] = s._mocap_pos[s.mocap_ids]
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
