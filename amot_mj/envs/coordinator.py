"""CoordinatorEnv: the high-level assignment of targets to cameras (phase 2 of the hierarchy)."""

from __future__ import annotations

import gymnasium as gym
import numpy as np
from gymnasium import spaces

from amot_mj.config import Config
from amot_mj.control import ScriptedExecutor
from amot_mj.encoding import (
    check_action_array,
    encode_rp,
    entity_bounds,
    rp_bounds,
)
from amot_mj.envs.common import (
    SimEnvMixin,
    check_seed,
    entity_observation,
    env_config,
    pair_presence,
    step_info,
)
from amot_mj.errors import ConfigError, UsageError, wrong_type
from amot_mj.geometry import target_scores
from amot_mj.layouts import sample_layout
from amot_mj.sim.simulation import Simulation


def coordinator_reward(vdm2c_steps, coverage_steps, cfg: Config) -> float:
    """Eq. 1 as docs/design.md ("The rewards") reads it: mean VDM2C over the period, or ``no_cover_reward`` (-0.1)
    when no target was covered by any camera at any step of the period (case b)."""
    if max(coverage_steps) == 0.0:
        return cfg.no_cover_reward
    return float(np.mean(vdm2c_steps))


class CoordinatorEnv(SimEnvMixin, gym.Env):
    """Assign targets to cameras every ``coordinator_period`` control steps; executors track.

    **Description.** The coordinator sees the global state S and outputs a binary assignment
    g (n x m). For the next ``coordinator_period`` control steps the executor object turns each
    camera toward its assigned targets. The executor is any object with the
    `amot_mj.policies.ExecutorPolicy` interface: ``reset(seed)`` and
    ``act(rp (n, m, 3) float32, assignment (n, m) bool) -> (n,) int actions``; by default the
    scripted `amot_mj.policies.ScriptedExecutor`, in phase 2 the frozen trained executors.

    **Action space.** ``MultiBinary(n m)``: index ``i m + j`` = 1 assigns target j to camera i.

    **Observation space.** ``Box(3 n m)`` float32, the global state S of `MultiCameraEnv`:
    index ``3 (i m + j) + 0/1/2`` = yaw / (hfov/2), pitch / (vfov/2), distance / max_range.
    With ``features="entity"``: ``Box(7 n m)``, every pair's `amot_mj.encoding.entity_features`
    (index ``7 (i m + j) + f``), the input of the layout-free coordinator.

    **Layouts and events** (``features="entity"`` only). With a config's ``layout`` the arena is
    built for the largest layout (n and m above are its capacity) and every reset draws the
    episode's layout first, from the reset's generator; with events, cameras fail and targets
    leave and enter as in `MultiCameraEnv`. Pairs of an absent camera or target have all-zero
    features, their assignment bits are ignored, and the metrics count the targets present.

    **Rewards** (eq. 1): the mean VDM2C over the period's control steps, or ``no_cover_reward``
    (-0.1) if no target was covered at all during the period. ``info`` has ``reward_vdm2c`` (the
    period mean), ``no_cover`` (bool), the last step's ``vdm2c``, ``m2c``, ``coverage``,
    ``coverage_matrix``, ``period_vdm2c`` (the per-step values) and ``target_reward`` (m,): eq. 1
    per target, the period mean of each target's score s_j (or ``no_cover_reward`` for every
    target in case b); its mean over targets is the reward. Per-target credit assignment
    (`amot_mj.train.factored`) learns from it.

    **Returned values** are copies (observations) or read-only (``coverage_matrix``): mutating
    them never changes the environment. What the executor returns is validated every control
    step ((n,) integers in 0..8), so a faulty custom executor raises instead of moving a camera
    by more than one grid step.

    **Episode end.** Truncated once ``episode_steps`` control steps have run (the last period may
    be shorter); never terminated.

    Args:
        cfg: A `Config`, or a preset name or YAML path for `load_config`.
        executor: An `amot_mj.policies.ExecutorPolicy`; None: the scripted tracker
            (`amot_mj.policies.ScriptedExecutor`).
        features: ``"state"`` (the paper's global state S) or ``"entity"`` (per-pair entity
            features; needed for a layout distribution or events).

    Raises:
        ArgumentTypeError: ``executor`` lacks a callable ``act`` or ``reset``, or ``features``
            is not a str (a UsageError and a TypeError).
        ConfigError: Unknown ``features``, or a layout distribution or events with
            ``features="state"``.
    """

    metadata = {"render_modes": []}

    def __init__(self, cfg: Config | str = "n4m5", executor=None, features: str = "state"):
        self.cfg = env_config(cfg, "CoordinatorEnv")
        if not isinstance(features, str):
            raise wrong_type("CoordinatorEnv(features=...)", "features", features,
                             "a str, 'state' or 'entity'")
        if features not in ("state", "entity"):
            raise ConfigError(f"CoordinatorEnv: features={features!r:.40} is not 'state' or "
                              "'entity'")
        if features == "state" and (self.cfg.layout is not None or self.cfg.events):
            raise ConfigError("CoordinatorEnv: a layout distribution (config field layout) or "
                              "events need features='entity', the layout-free coordinator's "
                              "input; the paper's global state S holds one fixed layout")
        self.features = features
        if executor is None:
            executor = ScriptedExecutor(self.cfg)
        lacks = [attr for attr in ("act", "reset") if not callable(getattr(executor, attr, None))]
        if lacks:
            raise wrong_type("CoordinatorEnv(executor=...)", "executor", executor,
                             "None or an amot_mj.policies.ExecutorPolicy (callable .act() and "
                             f".reset(); this one lacks {' and '.join(f'.{a}()' for a in lacks)})")
        self.executor = executor
        self._executor_where = f"the actions of executor {type(executor).__name__}.act()"
        self.sim = Simulation(self.cfg)
        n, m = self.sim.n, self.sim.m
        low, high = rp_bounds(self.cfg) if features == "state" else entity_bounds(self.cfg)
        self.observation_space = spaces.Box(np.tile(low, n * m), np.tile(high, n * m),
                                            dtype=np.float32)
        self.layout = None  # the episode's layout (amot_mj.layouts.Layout) with cfg.layout
        self.action_space = spaces.MultiBinary(n * m)
        self.geometry = None
        self._rp = None

    def _obs(self):
        self.geometry = self.sim.observe()
        self._rp = encode_rp(self.cfg, self.geometry)
        return self.observation()

    def seen(self) -> np.ndarray:
        """(n, m) bool: the pairs whose camera and target are both present now."""
        return pair_presence(self.sim)

    def observation(self) -> np.ndarray:
        """The current observation (a new flat float32 array; see the class doc)."""
        if self.features == "state":
            return self._rp.reshape(-1).copy()
        return entity_observation(self.sim, self._rp).reshape(-1)

    def reset(self, *, seed: int | None = None, options: dict | None = None):
        """Start an episode: cameras at their initial poses (``camera_init``), the executor reset.

        Args:
            seed: Reseeds the episode's generator (Gymnasium's rule: None goes on with it); the
                executor is reset with the same seed.
            options: Unused (Gymnasium's signature).

        Returns:
            ``(obs, info)``: the (3 n m,) float32 global state, and ``info`` with ``t`` = 0.

        Raises:
            UsageError: ``seed`` is not a non-negative int or None.
        """
        seed = check_seed(seed, "CoordinatorEnv.reset")
        super().reset(seed=seed)
        if self.cfg.layout is not None:  # drawn first, from the reset's own generator
            self.layout = sample_layout(self.cfg.layout, self.np_random, self.cfg.arena_size)
            self.sim.set_layout(self.layout)
        self.sim.reset(self.np_random, init=self.cfg.camera_init)
        self.executor.reset(seed=seed)
        obs = self._obs()
        return obs, {**step_info(self.geometry), "t": 0}

    def assignment_from_action(self, action) -> np.ndarray:
        """The (n, m) bool assignment of an action of shape (n m,) or (n, m) with entries 0 / 1;
        UsageError (a ValueError) for a wrong shape or values, `amot_mj.errors.ArgumentTypeError`
        (a UsageError and a TypeError) for a non-binary dtype or no array at all."""
        a = np.asarray(action)
        n, m = self.sim.n, self.sim.m
        if a.shape not in ((n * m,), (n, m)):
            space = f"the action space MultiBinary({n * m})"
            if a.dtype.kind in "OUSV":  # None, a dict, a string: not numbers at all
                raise wrong_type("CoordinatorEnv.step", "action", action,
                                 f"an array of 0/1 of shape ({n * m},) or ({n}, {m}) ({space})")
            raise UsageError(f"assignment must have shape ({n * m},) or ({n}, {m}) ({space}), "
                             f"got {a.shape} ({type(action).__name__})")
        if a.dtype.kind not in "biu":
            if a.dtype.kind == "f" and np.all(np.isfinite(a)) and np.all((a == 0) | (a == 1)):
                pass
            else:
                raise wrong_type("CoordinatorEnv.step", "action", action, "binary integers "
                                 f"(0/1) of MultiBinary({n * m}), not dtype {a.dtype}")
        if np.any((a != 0) & (a != 1)):
            raise UsageError("assignment entries must be 0 or 1")
        g = a.reshape(n, m).astype(bool)
        return g if self.features == "state" else g & self.seen()  # absent pairs: ignored

    def step(self, action):
        """Assign targets and let the executor track them for one period.

        A period is ``coordinator_period`` control steps, fewer at the episode's end.

        Args:
            action: The assignment: shape (n m,) or (n, m), entries 0 or 1.

        Returns:
            Gymnasium's ``(obs, reward, terminated, truncated, info)``; the reward and
            ``info`` are described in the class docstring.

        Raises:
            UsageError: The assignment has a wrong shape or values (a ValueError), or is not
                binary (an `amot_mj.errors.ArgumentTypeError`, also a TypeError).
            RuntimeError: The episode is over (or was never reset).
        """
        assignment = self.begin_decision(action)
        for _ in range(self.period_steps()):
            self.sim.step(self.executor_actions(assignment))
            g = self.sim.observe()
            self.record(g, encode_rp(self.cfg, g))
        return self.end_decision()

    # The pieces of `step`, also for a vectorised env that steps many copies' simulations as
    # one batch (`amot_mj.train.sb3_envs.CoordinatorVecEnv`) between them.
    def begin_decision(self, action) -> np.ndarray:
        """Validate a decision and open its period; returns the (n, m) bool assignment."""
        assignment = self.assignment_from_action(action)
        if self.geometry is None or self.sim.episode_over:
            raise RuntimeError("step() called on a finished (or never reset) episode; call reset()")
        self._period = ([], [], [], [])  # VDM2C, coverage, coverage matrix, triangulation
        return assignment

    def period_steps(self) -> int:
        """Control steps of the open period (the last one of an episode may be shorter)."""
        return min(self.cfg.coordinator_period, self.cfg.episode_steps - self.sim.t)

    def executor_actions(self, assignment: np.ndarray) -> np.ndarray:
        """The executor's validated (n,) actions for the current state."""
        return check_action_array(self.executor.act(self._rp, assignment), self.sim.n,
                                  self._executor_where)

    def record(self, g, rp: np.ndarray) -> None:
        """Take one control step's geometry ``g`` and encoded state ``rp`` (n, m, 3)."""
        self.geometry, self._rp = g, rp
        for out, x in zip(self._period, (g.metrics["vdm2c"], g.metrics["coverage"], g.covered,
                                         g.tri), strict=True):
            out.append(x)

    def end_decision(self):
        """Close the period: ``(obs, reward, terminated, truncated, info)`` of the step."""
        vd, cov, covered, tri = self._period
        reward = coordinator_reward(vd, cov, self.cfg)
        per_target = (np.full(self.sim.m, self.cfg.no_cover_reward) if max(cov) == 0.0
                      else target_scores(np.stack(covered), np.stack(tri)).mean(axis=0))
        info = {**step_info(self.geometry), "t": self.sim.t, "reward_vdm2c": float(np.mean(vd)),
                "no_cover": max(cov) == 0.0, "period_vdm2c": np.array(vd),
                "target_reward": per_target}
        truncated = self.sim.episode_over
        return self.observation(), reward, False, truncated, info
