"""The Oracle ceiling: the best VDM2C over every pan/tilt setting on the step grid, per step."""

from __future__ import annotations

import itertools

import mujoco
import numpy as np

from amot_mj import geometry, metrics
from amot_mj.encoding import encode_actions
from amot_mj.policies.base import Policy
from amot_mj.policies.source import rule
from amot_mj.sim.core import coverage


class OracleSolver:
    """Exact per-step maximum of VDM2C over all grid poses of all cameras.

    The camera frames of every grid pose are read from MuJoCo once (each camera's frame depends
    only on its own joints, so pose p is set on all cameras at once). Per step, every pose's
    coverage pattern (a bitmask over targets) is computed for all cameras in one vectorised
    call; a pattern that is a strict subset of another pattern of the same camera can never do
    better (covering more never lowers VDM2C), so only each camera's maximal patterns are
    combined, and all their combinations are scored exactly.

    Args:
        sim: The simulation whose cameras, grid limits and targets are searched (an env's
            ``sim``); its cameras' frames are read for every grid pose at once.
        chunk: Combinations of maximal patterns scored per vectorised call (bounds the memory
            of one call, not the result).
    """

    def __init__(self, sim, chunk: int = 8192):
        self.sim, self.cfg, self.chunk = sim, sim.cfg, chunk
        pans = np.arange(sim.pan_lim[0], sim.pan_lim[1] + 1)
        tilts = np.arange(sim.tilt_lim[0], sim.tilt_lim[1] + 1)
        self.grid = np.array(list(itertools.product(pans, tilts)))  # (P, 2) grid indices
        self.bits = 1 << np.arange(sim.m)
        self._mounts = None
        self._read_frames()

    def _mount_key(self) -> bytes:
        model, ids = self.sim.model, self.sim.mount_body_ids
        return model.body_pos[ids].tobytes() + model.body_quat[ids].tobytes()

    def _read_frames(self) -> None:
        """Every grid pose's camera frames for the cameras' current mounts (again whenever a
        layout moves them)."""
        sim = self.sim
        data = mujoco.MjData(sim.model)
        data.mocap_pos[:] = sim.data.mocap_pos
        xmat = np.empty((len(self.grid), sim.n, 9))
        for p, (a, b) in enumerate(self.grid):
            data.qpos[sim.pan_qadr] = a * sim.step_rad
            data.qpos[sim.tilt_qadr] = b * sim.step_rad
            mujoco.mj_kinematics(sim.model, data)
            mujoco.mj_camlight(sim.model, data)
            xmat[p] = data.cam_xmat[sim.cam_ids]
        self.pose_xmat = xmat
        self.cam_xpos = data.cam_xpos[sim.cam_ids].copy()  # on both hinge axes: pose-independent
        self._mounts = self._mount_key()

    def solve(self, target_pos: np.ndarray):
        """The best configuration of every camera's grid pose for the targets' positions.

        With a layout, only the cameras and targets present count: an absent or failed camera
        covers nothing, an absent target is covered by nobody, and the metrics average over the
        targets present (as the environment's own). Also sets ``last_pose_index`` (n,),
        ``last_assignment`` (n, m) bool, the best coverage pattern, and ``last_margin``, its
        VDM2C (a fraction) above the best other combination of maximal patterns (inf where
        there is none): how near the choice is to a tie.

        Args:
            target_pos: (m, 3) world positions of the targets, in metres.

        Returns:
            (metrics, poses): {metric name: float} of the best configuration, and (n, 2) int
            grid indices (pan, tilt) per camera: among the poses covering its best pattern, the
            nearest its current setpoint.
        """
        cfg, n, sim = self.cfg, self.sim.n, self.sim
        if self._mount_key() != self._mounts:  # a layout moved the cameras
            self._read_frames()
        visible = self.sim.line_of_sight(target_pos, self.cam_xpos)  # pose-independent
        *_, cov = coverage(cfg, self.cam_xpos[None], self.pose_xmat, target_pos,
                           None if visible is None else visible[None])  # (P, n, m)
        cams, targets = sim.cams_present, sim.targets_present
        count = None
        if not (cams.all() and targets.all()):
            cov &= cams[None, :, None] & targets[None, None, :]
            count = max(int(targets.sum()), 1)
        patterns = cov.astype(np.int64) @ self.bits  # (P, n)
        tri = geometry.triangulation_angles(self.cam_xpos, target_pos)
        maximal = []
        for i in range(n):  # loop over cameras (not targets): <= 16 small unique() calls
            u = np.unique(patterns[:, i])
            sup = ((u[:, None] | u[None, :]) == u[None, :]) & (u[:, None] != u[None, :])
            maximal.append(u[~sup.any(axis=1)])
        mesh = np.stack(np.meshgrid(*maximal, indexing="ij"), axis=-1).reshape(-1, n)
        best_val, second, best_combo, best_met = -1.0, -np.inf, None, None
        for s in range(0, len(mesh), self.chunk):
            combos = mesh[s:s + self.chunk]
            covered = ((combos[..., None] & self.bits) != 0)  # (C, n, m)
            met = metrics.compute(covered, tri[None], count)
            vals = met["vdm2c"]
            c = int(np.argmax(vals))
            runner = float(np.partition(vals, -2)[-2]) if len(vals) > 1 else -np.inf
            if vals[c] > best_val:
                second = max(best_val if best_combo is not None else -np.inf, runner)
                best_val, best_combo = float(vals[c]), combos[c]
                best_met = {k: float(v[c]) for k, v in met.items()}
            else:
                second = max(second, float(vals[c]))
        self.last_margin = best_val - second
        # For each camera: the pose nearest its current setpoint among those covering its pattern.
        current = np.stack([self.sim.pan_idx, self.sim.tilt_idx], axis=-1)  # (n, 2)
        ok = (patterns & best_combo[None]) == best_combo[None]  # (P, n)
        d = np.abs(self.grid[:, None, :] - current[None]).sum(-1)  # (P, n)
        self.last_pose_index = np.argmin(np.where(ok, d, np.iinfo(np.int64).max), axis=0)
        poses = self.grid[self.last_pose_index]
        # the best coverage pattern as an (n, m) assignment: camera i should cover target j
        self.last_assignment = (best_combo[:, None] & self.bits[None]) != 0
        return best_met, poses


class Oracle(Policy):
    """The ceiling row: reports, as its per-step metrics, the exact best VDM2C over all grid poses
    (ignoring how fast cameras turn), and moves each camera one step toward its best pose so a
    rollout of it can be watched. No policy can beat its metrics.

    Args:
        env: The `MultiCameraEnv` it acts on; an `OracleSolver` is built on its ``sim``.
    """

    name = "oracle"
    source = rule("an exact search (the best VDM2C over all grid poses)")

    def __init__(self, env):
        super().__init__(env)
        self.solver = OracleSolver(env.sim)
        self._cache_t, self._cache = -1, None

    def _solution(self):
        sim = self.env.sim
        if self._cache_t != sim.t or self._cache is None:
            self._cache = self.solver.solve(sim.target_pos.copy())
            self._cache_t = sim.t
        return self._cache

    def reset(self, seed: int | None = None) -> None:
        """Forget the cached solution.

        Args:
            seed: The episode's seed (unused: the search is exact).
        """
        self._cache_t, self._cache = -1, None

    def act_array(self, observations: dict) -> np.ndarray:
        """Actions that move each camera one grid step per axis toward its best pose.

        Args:
            observations: {agent: (3m,) float32 observation} of the live agents (not read).

        Returns:
            (n,) int actions in 0..8, one per camera in agent order.
        """
        _, poses = self._solution()
        sim = self.env.sim
        pan = np.sign(poses[:, 0] - sim.pan_idx)
        tilt = np.sign(poses[:, 1] - sim.tilt_idx)
        return encode_actions(pan, tilt)

    def step_metrics(self) -> dict:
        """The exact best metrics over all grid poses for the current target positions.

        Returns:
            {metric name: float} of the best configuration (`OracleSolver.solve`).
        """
        met, _ = self._solution()
        return met

    def step_sensing(self):
        """The cameras at the best configuration's poses, covering its pattern.

        Returns:
            (cam_xpos (n, 3) world positions, cam_xmat (n, 9) flattened rotation matrices at the
            best poses, covered (n, m) bool: the best coverage pattern).
        """
        self._solution()
        s = self.solver
        xmat = s.pose_xmat[s.last_pose_index, np.arange(self.env.sim.n)]
        return s.cam_xpos, xmat, s.last_assignment
