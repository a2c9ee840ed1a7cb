"""Greedy baseline (paper IV.C as docs/design.md reads it)."""

from __future__ import annotations

import numpy as np

from amot_mj.control import toward
from amot_mj.encoding import encode_actions
from amot_mj.policies.base import Policy
from amot_mj.policies.source import rule


class Greedy(Policy):
    """Each camera turns toward the centre (yaw / pitch) of the targets now in its view; a camera
    with none in view sweeps its pan range (reversing at the limits) and returns its tilt home.

    Reads the environment's ground-truth geometry (`env.geometry`) for "in view".

    Args:
        env: The `MultiCameraEnv` it acts on; its ``step_deg`` sets the deadband (half a step)
            within which a camera counts as facing the centre.
    """

    name = "greedy"
    source = rule("a rule (each camera turns toward the targets in its view)")

    def __init__(self, env):
        super().__init__(env)
        self.sim = env.sim
        self.deadband = np.radians(env.cfg.step_deg) / 2
        self.sweep = np.ones(self.sim.n, dtype=np.int64)

    def reset(self, seed: int | None = None) -> None:
        """Start the idle sweeps afresh: even cameras sweep their pan up, odd ones down.

        Args:
            seed: The episode's seed (unused: the policy has no randomness).
        """
        # Alternate initial sweep directions so neighbours do not sweep in lockstep.
        self.sweep = np.where(np.arange(self.sim.n) % 2 == 0, 1, -1)

    def act_array(self, observations: dict) -> np.ndarray:
        """Actions from the environment's ground-truth geometry: toward the centre of the targets
        in view, else the pan sweep with the tilt returning home.

        Args:
            observations: {agent: (3m,) float32 observation} of the live agents (not read).

        Returns:
            (n,) int actions in 0..8, one per camera in agent order.
        """
        g, sim = self.env.geometry, self.sim
        pan, tilt = toward(g.yaw, g.pitch, g.covered, self.deadband)
        idle = ~g.covered.any(axis=-1)
        at_lo, at_hi = sim.pan_idx <= sim.pan_lim[0], sim.pan_idx >= sim.pan_lim[1]
        self.sweep = np.where(idle & at_hi, -1, np.where(idle & at_lo, 1, self.sweep))
        pan = np.where(idle, self.sweep, pan)
        tilt = np.where(idle, np.sign(sim.home_tilt - sim.tilt_idx), tilt)
        return encode_actions(pan, tilt)
