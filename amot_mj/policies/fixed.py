"""Fixed cameras: the floor every controller should clear."""

from __future__ import annotations

import numpy as np

from amot_mj.policies.base import Policy
from amot_mj.policies.source import rule

HOLD = 4  # the action that keeps a camera's pan and tilt setpoints


class Fixed(Policy):
    """Every camera holds its initial pose all episode (action 4 for every camera, every step):
    what the arena's cameras cover with no control at all. It needs no training and reads
    nothing."""

    name = "fixed"
    source = rule("a rule (every camera holds its initial pose)")

    def act_array(self, observations: dict) -> np.ndarray:
        """The hold action for every camera, whatever it observes.

        Args:
            observations: {agent: (3m,) float32 observation} of the live agents (not read).

        Returns:
            (n,) int64, action 4 (hold) for every camera.
        """
        return np.full(len(self.agents), HOLD, dtype=np.int64)
