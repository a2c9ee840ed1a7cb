"""MultiCameraEnv: every camera an agent (PettingZoo ParallelEnv)."""

from __future__ import annotations

import functools

import numpy as np
from gymnasium import spaces
from gymnasium.utils import seeding
from pettingzoo import ParallelEnv

from amot_mj import reconstruction
from amot_mj.config import Config
from amot_mj.encoding import (
    N_ACTIONS,
    STAY,
    check_action,
    check_action_array,
    encode_rp,
    rp_bounds,
)
from amot_mj.envs.common import (
    SimEnvMixin,
    check_render_mode,
    check_seed,
    entity_observation,
    env_config,
    pair_presence,
    readonly,
    step_info,
)
from amot_mj.errors import UsageError, wrong_type
from amot_mj.layouts import sample_layout
from amot_mj.sim.simulation import Simulation


class MultiCameraEnv(SimEnvMixin, ParallelEnv):
    """Every pan-tilt camera is an agent; the team shares the reward VDM2C_t.

    **Description.** n cameras on the boundary of the arena track m targets that walk between
    random waypoints (docs/design.md). This is the setting of the MAPPO / MADDPG baselines and the one
    every policy (Greedy, Oracle, the hierarchy) is evaluated on.

    **Agents.** ``cam0 .. cam{n-1}``; camera i is MuJoCo camera ``rig{i}/cam{i}``.

    **Action space** (per agent): ``Discrete(9)``, ``a = 3 * (pan + 1) + (tilt + 1)`` with pan, tilt
    in {-1, 0, +1}: pan +1 turns 5 deg (``step_deg``) counter-clockwise (image-left), tilt +1 turns
    5 deg up. 4 stays. Setpoints are clipped to the joint ranges.

    **Observation space** (per agent): ``Box(3 m)``, float32; for target j = 0..m-1, index
    ``3 j + 0``: yaw / (hfov / 2) (target right of the optical axis > 0, unitless), ``3 j + 1``:
    pitch / (vfov / 2) (above > 0), ``3 j + 2``: 3D distance / max_range. A target is inside the
    frustum when both angle features lie in (-1, 1).

    **State** (``state()``): the global state S = (rp_11, ..., rp_1m, rp_21, ..., rp_nm), the
    agents' observations concatenated in agent order, ``Box(3 n m)``.

    **Rewards.** Every agent receives VDM2C_t in [0, 1] (docs/design.md, "Coverage and VDM2C").

    **Info** (every agent its own dict, with the same content): ``vdm2c``, ``m2c``, ``coverage``
    (floats), ``coverage_matrix`` ((n, m) bool, camera i covers target j; read-only), ``t``
    (control step), and with a detector (absent with ``detector="none"``) two (m,) arrays:
    ``reconstructed`` (bool: two or more cameras cover the target, every covering camera detects
    it and the detections are triangulated, `amot_mj.reconstruction`) and
    ``reconstruction_error`` (metres, the triangulation's distance to the truth where
    ``reconstructed``, 0.0 elsewhere). Every number in an info is finite, so two resets with the
    same seed give equal infos (PettingZoo's ``parallel_seed_test``); read the errors through the
    mask, e.g. ``reconstruction.summarise(err, reconstructed)``. The detector's noise has its own
    generator, seeded from the episode's seed, so it never changes the trajectory; the vectorised
    fast path `step_array` computes no reconstruction. Observations and ``rp`` are read-only
    views: mutating what the environment returns raises instead of changing what other agents
    see.

    **Layouts and events** (`amot_mj.layouts`, off by default). With a config's ``layout``
    (``{n: [lo, hi], m: [lo, hi], mounts: perimeter | random}``) the arena is built for the largest
    layout: ``possible_agents`` are its cameras, and every reset draws the episode's n, m and
    mounts (``self.layout``) from the reset's own generator before anything else; ``agents`` are
    the n cameras present. With ``camera_failure_rate`` > 0 a camera fails at a step drawn at
    reset (it stops moving and sensing) and is a terminated agent, by PettingZoo's agent-death
    rules, while the team reward goes on; with ``target_leave_rate`` / ``target_enter_rate`` a
    target leaves the arena or a new one enters a free slot of the largest layout. Then each
    agent observes ``Box(4 m)``: per target yaw, pitch, distance and 1 where the target is
    present (all four 0 for an absent one), and the metrics average over the targets present.

    **Starting state.** Cameras at home (looking at the centre; ``camera_init="random"``: a
    random grid pose), targets uniform in the arena.

    **Episode end.** Truncated after ``episode_steps`` control steps; never terminated.

    ``model`` and ``data`` are the MuJoCo model and data, for read-only inspection.

    Args:
        cfg: A `Config`, or a preset name or YAML path for `load_config`.
        render_mode: None, or ``"rgb_array"`` (a tiled frame of every camera, see
            `amot_mj.render`).

    Raises:
        UsageError: ``cfg`` is not a config, preset or path, or ``render_mode`` is neither None
            nor ``"rgb_array"``.
    """

    metadata = {"name": "amot_mj_multi_camera_v0", "render_modes": ["rgb_array"], "render_fps": 10}

    def __init__(self, cfg: Config | str = "n4m5", render_mode: str | None = None):
        self.cfg = env_config(cfg, "MultiCameraEnv")
        self.render_mode = check_render_mode(render_mode, "MultiCameraEnv")
        self.sim = Simulation(self.cfg)
        self.possible_agents = [f"cam{i}" for i in range(self.sim.n)]
        self._camera = {a: i for i, a in enumerate(self.possible_agents)}  # agent -> camera i
        self.agents: list[str] = []
        self._live = frozenset()
        low, high = rp_bounds(self.cfg)
        # who is there changes (layouts, events): a fourth feature per target, 1 where present
        self._masked = self.cfg.layout is not None or self.cfg.events
        if self._masked:
            low, high = np.append(low, 0.0).astype(np.float32), np.append(high, 1.0).astype(np.float32)
        m, n, k = self.sim.m, self.sim.n, len(low)
        self._obs_space = spaces.Box(np.tile(low, m), np.tile(high, m), dtype=np.float32)
        self._act_space = spaces.Discrete(N_ACTIONS)
        self.state_space = spaces.Box(np.tile(low, n * m), np.tile(high, n * m), dtype=np.float32)
        self._np_random, _ = seeding.np_random(None)
        self._rp = np.zeros((n, m, k), dtype=np.float32)
        self.layout = None  # the current episode's layout (amot_mj.layouts.Layout) with cfg.layout
        self.geometry = None  # the latest amot_mj.sim.core.Geometry (ground truth, for tools)
        self._det_seed, self._det_episode, self._det_rng = None, -1, None
        self._seg = None  # (renderer, cameras) of the render detector, made on first use

    @functools.cache  # noqa: B019 - spaces are per env and immutable
    def observation_space(self, agent):
        """Every agent's observation space, ``Box(3 m)`` float32 (see the class doc)."""
        return self._obs_space

    @functools.cache  # noqa: B019
    def action_space(self, agent):
        """Every agent's action space, ``Discrete(9)`` (see the class doc)."""
        return self._act_space

    def _observe(self):
        self.geometry = self.sim.observe()
        self._rp = readonly(self._encode(self.geometry))
        flat = self._rp.reshape(self.sim.n, -1)
        if self._masked:  # the live agents only
            return {a: flat[i] for i, a in enumerate(self.possible_agents) if a in self._live}
        return {a: flat[i] for i, a in enumerate(self.possible_agents)}

    def _encode(self, g) -> np.ndarray:
        """(n, m, 3) encoded features; with a layout distribution (n, m, 4): zeros for absent
        cameras and targets, and the targets' presence as the fourth feature."""
        rp = encode_rp(self.cfg, g)
        if not self._masked:
            return rp
        seen = pair_presence(self.sim)
        return np.concatenate([np.where(seen[..., None], rp, 0.0),
                               seen[..., None]], axis=-1).astype(np.float32)

    def reset(self, seed: int | None = None, options: dict | None = None):
        """Start an episode: cameras at their initial poses, targets uniform in the arena.

        With a config's ``layout``, the episode's layout is drawn first, from the same
        generator.

        Args:
            seed: Reseeds the episode's generator; None goes on with the current one (seeded
                from the operating system on the first reset).
            options: Unused (PettingZoo's signature).

        Returns:
            ``(observations, infos)``: one entry per agent of ``agents``.

        Raises:
            UsageError: ``seed`` is not a non-negative int or None.
        """
        seed = check_seed(seed, "MultiCameraEnv.reset")
        if seed is not None or self._np_random is None:
            self._np_random, _ = seeding.np_random(seed)
        if self.cfg.layout is not None:  # drawn first, from the reset's own generator
            self.layout = sample_layout(self.cfg.layout, self._np_random, self.cfg.arena_size)
            self.sim.set_layout(self.layout)
        self.sim.reset(self._np_random, init=self.cfg.camera_init)
        self.agents = [a for a, on in zip(self.possible_agents, self.sim.cams_present,
                                          strict=True) if on]
        self._live = frozenset(self.agents)
        self._reset_detector(seed)
        obs = self._observe()
        info = self._info(0)
        return obs, {a: dict(info) for a in self.agents}

    def _reset_detector(self, seed: int | None) -> None:
        if seed is not None:
            self._det_seed, self._det_episode = int(seed), 0
        else:
            if self._det_seed is None:  # never seeded: a seed of its own, drawn once
                import secrets

                self._det_seed = secrets.randbits(63)
            self._det_episode += 1
        self._det_rng = reconstruction.detector_rng(self._det_seed, self._det_episode)

    def reconstruction_errors(self, cam_xpos=None, cam_xmat=None, covered=None) -> np.ndarray:
        """(m,) errors (m) of reconstructing every target from this instant's detections (NaN:
        fewer than two detections; the info reports them as `reconstruction.as_reported` does);
        draws the detector's noise. Given camera frames and a
        coverage matrix (the Oracle's best poses), the projection detector senses from those
        instead of the cameras' own."""
        g, sim = self.geometry, self.sim
        if cam_xpos is not None:
            return reconstruction.measure(self.cfg, cam_xpos, cam_xmat, sim.target_pos, covered,
                                          self._det_rng)
        render = None
        if self.cfg.detector == "render":
            from amot_mj.drawing.offscreen import make_renderer, scene_option

            if self._seg is None:
                self._seg = make_renderer(sim.model, self.cfg.render_height, self.cfg.render_width)
            render = (self._seg, sim.data, [int(c) for c in sim.cam_ids], sim.target_geom_ids,
                      scene_option())
        return reconstruction.measure(self.cfg, sim.cam_xpos, sim.cam_xmat, sim.target_pos,
                                      g.covered, self._det_rng, detector=self.cfg.detector,
                                      render=render)

    def _info(self, t: int) -> dict:
        info = {**step_info(self.geometry), "t": t}
        if self.cfg.detector != "none":
            err, ok = reconstruction.as_reported(self.reconstruction_errors())
            info["reconstruction_error"], info["reconstructed"] = readonly(err), readonly(ok)
        return info

    def actions_array(self, actions: dict) -> np.ndarray:
        """Validate a dict of actions (one per live agent) into an (n,) int array."""
        if not isinstance(actions, dict):
            raise wrong_type("MultiCameraEnv.step", "actions", actions, "a dict agent -> int in "
                             f"0..{N_ACTIONS - 1} (every agent's action space "
                             f"Discrete({N_ACTIONS}))")
        if actions.keys() != self._live:
            missing = sorted(set(self.agents) - set(actions), key=str)
            unknown = sorted(set(actions) - set(self.agents), key=str)
            raise UsageError(f"actions must name every live agent exactly once; missing {missing}, "
                             f"unknown {unknown} (live agents: {self.agents})")
        return np.array([check_action(actions[a], f"action of {a}") if a in self._live else STAY
                         for a in self.possible_agents])

    def step(self, actions: dict):
        """Move every camera by its action in 0..8 for one control step.

        After the last step ``agents`` is empty.

        Args:
            actions: {agent: action in 0..8} for the live agents.

        Returns:
            PettingZoo's ``(observations, rewards, terminations, truncations, infos)``, each a
            dict by agent; every agent's reward is the step's VDM2C.

        Raises:
            UsageError: ``actions`` is not such a dict, or an action is not an integer in 0..8
                (an `amot_mj.errors.ArgumentTypeError`, also a TypeError, for a wrong type).
            RuntimeError: The episode is over (or was never reset).
        """
        if not self.agents:
            raise RuntimeError("step() called on a finished episode; call reset() first")
        self._step(self.actions_array(actions))
        obs = self._last_obs
        g = self.geometry
        r = g.metrics["vdm2c"]
        info = self._info(self.sim.t)
        done = self.sim.episode_over
        agents = self.agents
        rewards = dict.fromkeys(agents, r)
        terms = dict.fromkeys(agents, False)
        truncs = dict.fromkeys(agents, done)
        infos = {a: info.copy() for a in agents}
        if self.cfg.events:  # a camera that failed is a terminated agent; the team goes on
            present = self.sim.cams_present
            failed = [a for a in agents if not present[self._camera[a]]]
            terms.update(dict.fromkeys(failed, True))
            self.agents = [a for a in agents if a not in failed]
            self._live = frozenset(self.agents)
        if done:
            self.agents = []
            self._live = frozenset()
        return obs, rewards, terms, truncs, infos

    def step_array(self, actions: np.ndarray) -> np.ndarray:
        """Step with an array of actions: the fast path for vectorised trainers.

        Args:
            actions: (n,) integer actions in 0..8, one per camera (validated).

        Returns:
            The (n,) number of axes each camera moved.

        Raises:
            UsageError: ``actions`` has another shape, type or values.
            RuntimeError: ``episode_steps`` have run (call reset()).
        """
        return self._step(check_action_array(actions, self.sim.n))

    def _step(self, actions: np.ndarray) -> np.ndarray:
        if self.geometry is None or self.sim.episode_over:
            raise RuntimeError("step called on a finished (or never reset) episode; call reset()")
        moved = self.sim.step(actions)
        self._last_obs = self._observe()
        return moved

    def take_step(self, g, rp: np.ndarray | None = None) -> None:
        """Take the geometry ``g`` and encoding ``rp`` (n, m, 3) of a step that a World over
        many copies ran for this env (`amot_mj.marl.team_envs.VecMultiCamera`; what `step_array` computes
        itself); ``rp`` None: this env encodes ``g`` itself (as it does under layouts and
        events, with the presence feature)."""
        self.geometry, self._rp = g, readonly(self._encode(g) if rp is None else rp)

    @property
    def rp(self) -> np.ndarray:
        """(n, m, 3) encoded relative positions (the state S before flattening)."""
        return self._rp

    def entities(self) -> np.ndarray:
        """The current (n, m, 7) float32 `amot_mj.encoding.entity_features` of every (camera,
        target) pair, zeros for absent ones: the layout-free networks' view of the step (a new
        array; `amot_mj.envs.common.entity_observation`)."""
        return entity_observation(self.sim, self._rp)

    def state(self) -> np.ndarray:
        """The global state S (3 n m,) float32: every agent's observation in agent order (a
        copy)."""
        return self._rp.reshape(-1).copy()

    def close(self):
        """Release the detector's segmentation renderer and the frame renderer, if opened."""
        if self._seg is not None:
            self._seg.close()
            self._seg = None
        super().close()
