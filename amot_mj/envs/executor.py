"""ExecutorEnv: one camera tracking k assigned targets (the paper's Fig. 3)."""

from __future__ import annotations

import gymnasium as gym
import numpy as np
from gymnasium import spaces

from amot_mj import geometry
from amot_mj.config import Config
from amot_mj.encoding import N_ACTIONS, check_action, encode_rp, rp_bounds
from amot_mj.envs.common import (
    SimEnvMixin,
    check_render_mode,
    check_seed,
    env_config,
    refuse_layouts,
    step_info,
)
from amot_mj.errors import UsageError, wrong_type
from amot_mj.layouts import perimeter_point
from amot_mj.sim.core import observe_state
from amot_mj.sim.simulation import Simulation


def executor_reward(yaw: np.ndarray, pitch: np.ndarray, moved: int, cfg: Config,
                    covered: np.ndarray | None = None) -> dict:
    """Eq. 3-5 for one camera: terms that add up to ``reward``.

    ``reward_h`` = mean_j r^h_j, ``reward_v`` = mean_j r^v_j (eq. 4, 5 with alpha_max =
    ``executor_alpha`` x half FoV; 1 by default, docs/design.md "The rewards"),
    ``reward_cost`` = -beta * cost, cost = number of axes whose setpoint moved (0, 1, 2).
    Beyond the paper, with ``executor_cover_bonus`` = lambda > 0 (0 by default):
    ``reward_cover`` = lambda * mean_j covered_j, the share of the k targets the camera covers
    (``covered``, (k,) bool: frustum, range and line of sight), which is what VDM2C needs of an
    executor; eq. 4-5 alone are maximised by centring the targets' mean, which lets an outlier
    leave the frustum (docs/ablations.md, "Mean against midrange centring").
    """
    reward_h, reward_v = _mean_angle_rewards(yaw, pitch, cfg)
    terms = {"reward_h": reward_h, "reward_v": reward_v, "reward_cost": -cfg.beta * float(moved)}
    total = terms["reward_h"] + terms["reward_v"] + terms["reward_cost"]
    if cfg.executor_cover_bonus:
        if covered is None:
            raise ValueError("executor_cover_bonus > 0 needs the covered flags of the k targets")
        terms["reward_cover"] = cfg.executor_cover_bonus * float(np.mean(covered))
        total += terms["reward_cover"]
    terms["reward"] = total
    return terms


def _mean_angle_rewards(yaw: np.ndarray, pitch: np.ndarray, cfg: Config) -> list[float]:
    """[mean_j r^h_j, mean_j r^v_j]: `geometry.angle_reward` of the (k,) yaws and pitches
    (alpha_max = ``executor_alpha`` x the half FoVs). Below 8 targets on Python floats, summed
    in order: NumPy sums fewer than 8 values in order too, so it is the same float as the array
    path, which larger k take in one call over the (2, k) pair."""
    key = (cfg.executor_alpha, cfg.fovx_deg, cfg.fovy_deg)
    alpha = _ALPHA.get(key)
    if alpha is None:
        alpha = _ALPHA[key] = np.array([[cfg.executor_alpha * h] for h in cfg.half_fov])
    k = len(yaw)
    if k < 8:
        out = []
        for angles, amax in ((yaw.tolist(), float(alpha[0, 0])), (pitch.tolist(),
                                                                 float(alpha[1, 0]))):
            total = 0.0
            for a in angles:
                total += geometry.angle_reward(a, amax)
            out.append(total / k)
        return out
    both = np.empty((2, k))
    both[0], both[1] = yaw, pitch
    return (geometry.angle_reward(both, alpha).sum(axis=1) / k).tolist()


_ALPHA: dict[tuple, np.ndarray] = {}  # alpha_max of eq. 4-5, (2, 1), by (alpha, fovx, fovy)


class ExecutorEnv(SimEnvMixin, gym.Env):
    """One pan-tilt camera and k targets, all assigned to it: phase 1 of the hierarchy.

    **Description.** The executor's training ground (paper Fig. 3, IV.A). Each episode the
    camera is mounted at a random point of the boundary (``executor_mounts="perimeter"``) or at
    one of the config's mounts (``"config"``), starts at a random grid pose
    (``executor_init="random"``) or at home, and must keep its k targets near the image centre.
    The targets start uniform in the arena (``executor_targets="anywhere"``), or as a set that one
    grid pose of the camera covers together (``"coverable"``: what a coordinator assigns), or
    either, half the time (``"mixed"``).

    **Action space.** ``Discrete(9)``, as in `MultiCameraEnv`: ``a = 3 (pan + 1) + (tilt + 1)``.

    **Observation space.** ``Box(3 k)`` float32; for assigned target j (index order): ``3 j``:
    yaw / (hfov/2), ``3 j + 1``: pitch / (vfov/2), ``3 j + 2``: 3D distance / max_range.

    **Rewards** (eq. 3-5): ``reward = reward_h + reward_v + reward_cost`` with
    ``reward_h = mean_j r^h_j``, ``r^h = 1 - |yaw| / (hfov/2)`` inside the half FoV else -1, the
    same for pitch with vfov, ``reward_cost = -beta * (axes moved)``; with
    ``executor_cover_bonus`` = lambda > 0 (beyond the paper), ``+ reward_cover = lambda x (share
    of the k targets covered)``. The terms are in ``info`` with ``vdm2c``, ``m2c``, ``coverage``, ``coverage_matrix`` and ``n_covered``.

    **Episode end.** Truncated after ``episode_steps``; never terminated.

    ``model`` and ``data`` expose MuJoCo's model and data for read-only use.

    Args:
        cfg: A `Config`, or a preset name or YAML path for `load_config`.
        k: The number of targets assigned to the camera, 1..16.
        render_mode: None or ``"rgb_array"``.

    Raises:
        UsageError: ``k`` is not an integer in 1..16, or ``render_mode`` is not None or
            ``"rgb_array"`` (an `amot_mj.errors.ArgumentTypeError`, also a TypeError, where
            the type is wrong).
    """

    metadata = {"render_modes": ["rgb_array"], "render_fps": 10}

    def __init__(self, cfg: Config | str = "n4m5", k: int = 1, render_mode: str | None = None):
        self.cfg = env_config(cfg, "ExecutorEnv")
        refuse_layouts(self.cfg, "ExecutorEnv")
        if isinstance(k, bool) or not isinstance(k, (int, np.integer)):
            raise wrong_type("ExecutorEnv(k=...)", "k", k, "an int, the number of targets in "
                             "1..16")
        if not 1 <= k <= 16:
            raise UsageError(f"ExecutorEnv(k=...): k={int(k)} must be an integer number of "
                             "targets in 1..16")
        self.render_mode = check_render_mode(render_mode, "ExecutorEnv")
        self.k = int(k)
        self.sim = Simulation(self.cfg, mounts=[self.cfg.mounts[0]], n_targets=self.k)
        low, high = rp_bounds(self.cfg)
        self.observation_space = spaces.Box(np.tile(low, self.k), np.tile(high, self.k),
                                            dtype=np.float32)
        self.action_space = spaces.Discrete(N_ACTIONS)
        self.geometry = None

    def _sample_mount(self):
        cfg, rng = self.cfg, self.np_random
        if cfg.executor_mounts == "config":
            return cfg.mounts[int(rng.integers(len(cfg.mounts)))]
        return perimeter_point(float(rng.uniform(0.0, 4.0 * cfg.arena_size)), cfg.arena_size)

    def _coverable_targets(self, tries: int = 64, candidates: int = 256):
        """k target positions that one grid pose of the camera covers together (or None when
        no pose covered k of the candidate points in ``tries`` attempts)."""
        sim, cfg, rng = self.sim, self.cfg, self.np_random
        lo, hi = cfg.waypoint_margin, cfg.arena_size - cfg.waypoint_margin
        for _ in range(tries):
            pan = int(rng.integers(sim.pan_lim[0], sim.pan_lim[1] + 1))
            tilt = int(rng.integers(sim.tilt_lim[0], sim.tilt_lim[1] + 1))
            xpos, xmat = sim.pose_frame(0, pan, tilt)
            pts = np.column_stack([rng.uniform(lo, hi, size=(candidates, 2)),
                                   np.full(candidates, sim.z_target)])
            visible = sim.line_of_sight(pts, xpos[None])
            covered = np.flatnonzero(observe_state(cfg, xpos, xmat, pts, visible).covered[0])
            if len(covered) >= self.k:
                return pts[rng.choice(covered, size=self.k, replace=False), :2]
        return None

    def _obs(self):
        self.geometry = self.sim.observe()
        return encode_rp(self.cfg, self.geometry).reshape(-1)

    def reset(self, *, seed: int | None = None, options: dict | None = None):
        """Start an episode: the camera on a sampled mount, targets drawn by ``executor_targets``.

        The targets lie anywhere in the arena, or where the camera can cover them together, or
        either at random.

        Args:
            seed: Reseeds the episode's generator (Gymnasium's rule: None goes on with it).
            options: Unused (Gymnasium's signature).

        Returns:
            ``(obs, info)``: the (3k,) float32 observation, and ``info`` with ``n_covered``, the
            number of targets the camera covers.

        Raises:
            UsageError: ``seed`` is not a non-negative int or None.
        """
        super().reset(seed=check_seed(seed, "ExecutorEnv.reset"))
        self.sim.set_mount(0, self._sample_mount())
        mode, xy = self.cfg.executor_targets, None
        if mode == "coverable" or (mode == "mixed" and self.np_random.random() < 0.5):
            xy = self._coverable_targets()
        self.sim.reset(self.np_random, init=self.cfg.executor_init, target_xy=xy)
        obs = self._obs()
        return obs, {**step_info(self.geometry), "n_covered": int(self.geometry.covered.sum())}

    def step(self, action):
        """Move the camera by ``action`` for one control step.

        Args:
            action: An action in 0..8.

        Returns:
            Gymnasium's ``(obs, reward, terminated, truncated, info)``, with the reward terms of
            `executor_reward` in ``info``.

        Raises:
            UsageError: ``action`` is not an integer in 0..8 (an
                `amot_mj.errors.ArgumentTypeError`, also a TypeError, for a wrong type).
            RuntimeError: The episode is over (or was never reset).
        """
        moved = self.sim.step(np.array([self.begin_step(action)]))
        g = self.sim.observe()
        return self.end_step(g, encode_rp(self.cfg, g), int(moved[0]))

    # The two halves of `step`, also for a vectorised env that steps many copies' simulations as
    # one batch between them (`amot_mj.train.sb3_envs.ExecutorVecEnv`).
    def begin_step(self, action) -> int:
        """The validated action of a step of a running episode."""
        a = check_action(action)
        if self.geometry is None or self.sim.episode_over:
            raise RuntimeError("step() called on a finished (or never reset) episode; call reset()")
        return a

    def end_step(self, g, rp: np.ndarray, moved: int):
        """Take the step's geometry ``g``, encoded state ``rp`` (1, k, 3) and axes ``moved``:
        ``(obs, reward, terminated, truncated, info)``."""
        self.geometry = g
        terms = executor_reward(g.yaw[0], g.pitch[0], moved, self.cfg, g.covered[0])
        reward = terms.pop("reward")
        info = {**terms, **step_info(g), "n_covered": int(np.count_nonzero(g.covered))}
        truncated = self.sim.episode_over
        return rp.reshape(-1), reward, False, truncated, info
