"""Shared pieces of the environments: the per-step info, and `SimEnvMixin`.

The action and observation encoding lives below the environments, in `amot_mj.encoding`.
"""

from __future__ import annotations

import numpy as np

from amot_mj.encoding import entity_features
from amot_mj.sim.core import Geometry

__all__ = ["EpisodeTally", "SimEnvMixin", "check_render_mode", "check_seed",
           "entity_observation", "pair_presence", "readonly", "refuse_layouts", "step_info"]


def readonly(a: np.ndarray) -> np.ndarray:
    """``a`` marked read-only (in place): safe to hand to several consumers."""
    a.flags.writeable = False
    return a


def refuse_layouts(cfg, env: str, layouts: bool = True) -> None:
    """ConfigError where ``cfg`` has a layout distribution or events, which the environment
    ``env`` does not model yet (MultiCameraEnv does); ``layouts`` False: events alone."""
    from amot_mj.errors import ConfigError

    if layouts and cfg.layout is not None:
        raise ConfigError(f"{env} takes one fixed layout; config field layout (a new layout at "
                          "every reset) is for MultiCameraEnv; set layout: null")
    if cfg.events:
        raise ConfigError(f"{env} does not model events; set camera_failure_rate, "
                          "target_leave_rate and target_enter_rate to 0 (MultiCameraEnv models "
                          "them)")


def check_seed(seed, where: str) -> int | None:
    """A reset's ``seed`` as a Python int (NumPy's integers too) or None.

    Args:
        seed: The seed given to ``reset``.
        where: The call, named in errors (``"ExecutorEnv.reset"``).

    Returns:
        ``seed`` as an int, or None.

    Raises:
        ArgumentTypeError: ``seed`` is not an int or None (a bool counts as none).
        UsageError: ``seed`` is negative.
    """
    if seed is None or (type(seed) is int and seed >= 0):  # the common case: one type test
        return seed
    import numbers

    from amot_mj.errors import UsageError, wrong_type

    if isinstance(seed, bool) or not isinstance(seed, numbers.Integral):
        raise wrong_type(where, "seed", seed, "int or None (a non-negative integer)")
    if seed < 0:
        raise UsageError(f"{where}: seed={int(seed)} is negative; give an int >= 0 or None")
    return int(seed)


def check_render_mode(render_mode, env: str) -> str | None:
    """An environment's ``render_mode``: None or ``"rgb_array"``.

    Args:
        render_mode: The constructor's argument.
        env: The environment's class name, named in errors.

    Returns:
        ``render_mode``, unchanged.

    Raises:
        ArgumentTypeError: ``render_mode`` is neither None nor a str.
        UsageError: Another string.
    """
    if render_mode is None or render_mode == "rgb_array":
        return render_mode
    from amot_mj.errors import UsageError, wrong_type

    if not isinstance(render_mode, str):
        raise wrong_type(f"{env}(render_mode=...)", "render_mode", render_mode,
                         "None or 'rgb_array'")
    raise UsageError(f"{env}: render_mode={render_mode!r:.80} is not None or 'rgb_array'")


def pair_presence(sim) -> np.ndarray:
    """(n, m) bool: the pairs of a `amot_mj.sim.simulation.Simulation` whose camera and target
    are both present now (every pair on a fixed layout without events)."""
    return sim.cams_present[:, None] & sim.targets_present[None, :]


def entity_observation(sim, rp: np.ndarray) -> np.ndarray:
    """(n, m, 7) float32 `amot_mj.encoding.entity_features` of a simulation's pairs now: what
    the layout-free networks see (`CoordinatorEnv` with ``features="entity"``,
    `MultiCameraEnv.entities`).

    Args:
        sim: The `amot_mj.sim.simulation.Simulation` (its camera and target positions and
            presence).
        rp: (n, m, 3) encoded relative positions of the current step, or (n, m, 4) with the
            presence feature (`MultiCameraEnv` under layouts and events; the first three are
            read).

    Returns:
        (n, m, 7) float32 features, zeros for the pairs of an absent camera or target.
    """
    return entity_features(rp[..., :3], sim.cam_xpos, sim.target_pos, pair_presence(sim))


def step_info(obs: Geometry) -> dict:
    """The per-step info every environment reports (a new dict; its array is a read-only copy)."""
    return {**obs.metrics, "coverage_matrix": readonly(obs.covered.copy())}


class EpisodeTally:
    """The episodes of E copies, counted once: each copy's running return, score sum and length.

    ``add(rewards, done, scores=None, rows)`` takes one step of the copies in ``rows`` (all by
    default): rewards and scores (E',) (scores default to the rewards), done (E',) bool. It
    returns ``(return, mean score)`` for every episode that ended on this step, in copy order,
    and starts those copies afresh. Arrays are NumPy's or torch's (``xp``, on ``device``)."""

    def __init__(self, n: int, xp=np, device=None):
        kw = {} if xp is np else {"device": device}
        self.returns = xp.zeros(n, dtype=xp.float64, **kw)
        self.scores = xp.zeros(n, dtype=xp.float64, **kw)
        self.lengths = xp.zeros(n, dtype=xp.int64, **kw)

    def add(self, rewards, done, scores=None,
            rows: slice = slice(None)) -> list[tuple[float, float]]:
        """One step of the copies in ``rows``; the (return, mean score) of the episodes that
        ended (see the class doc)."""
        ret, score, length = self.returns[rows], self.scores[rows], self.lengths[rows]
        ret += rewards
        score += rewards if scores is None else scores
        length += 1
        if not done.any():
            return []
        finished = [(r, s / k) for r, s, k in zip(ret[done].tolist(), score[done].tolist(),
                                                   length[done].tolist(), strict=True)]
        ret[done], score[done], length[done] = 0.0, 0.0, 0
        return finished


class SimEnvMixin:
    """What every environment shares: ``model`` / ``data`` of its `Simulation` (read-only use),
    ``render()`` (a tiled RGB frame, with ``render_mode="rgb_array"``) and ``close()``."""

    sim = None
    geometry = None
    render_mode: str | None = None
    _renderer = None

    @property
    def model(self):
        """The MuJoCo model (``mujoco.MjModel``) of the simulation, for read-only inspection."""
        return self.sim.model

    @property
    def data(self):
        """The MuJoCo data (``mujoco.MjData``) of the simulation, for read-only inspection."""
        return self.sim.data

    def render(self):
        """A tiled RGB frame (H, W, 3) uint8 of every camera's view with the coverage drawn and the
        step's VDM2C in the caption; None unless ``render_mode="rgb_array"``."""
        if self.render_mode is None:
            return None
        from amot_mj.drawing.frames import FrameRenderer

        if self._renderer is None:
            self._renderer = FrameRenderer.for_sim(self.sim)
        # the mounts can move after compilation (ExecutorEnv samples one per episode)
        self._renderer.sync_mounts(self.sim.model)
        g = self.geometry
        return self._renderer.frame(self.data.qpos, self.data.mocap_pos, g.covered, None,
                                    f"t={self.sim.t}  VDM2C {100 * g.metrics['vdm2c']:.1f}")

    def close(self):
        """Release the renderer, if one was opened; the environment can render again afterwards."""
        if self._renderer is not None:
            self._renderer.close()
            self._renderer = None


def env_config(cfg, env: str):
    """An environment's ``cfg`` argument as a `Config`: a Config, or a preset name or YAML path
    (str or os.PathLike) loaded; UsageError naming the argument and its type otherwise."""
    import os

    from amot_mj.config import Config, load_config
    from amot_mj.errors import wrong_type

    if isinstance(cfg, Config):
        return cfg
    if isinstance(cfg, (str, os.PathLike)):
        return load_config(cfg)
    raise wrong_type(f"{env}(cfg=...)", "cfg", cfg, "an amot_mj.Config, a preset name or a "
                     "YAML path (str or os.PathLike)")
