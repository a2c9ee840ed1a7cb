"""The policy interfaces every method implements.

`Policy` acts on `MultiCameraEnv`:

```python
policy = make_policy("greedy", env)
obs, infos = env.reset(seed=0); policy.reset(seed=0)
while env.agents:
    obs, rewards, terms, truncs, infos = env.step(policy.act(obs))
```

`ExecutorPolicy` is the low-level interface the `CoordinatorEnv` drives cameras through.
"""

from __future__ import annotations

from typing import Protocol, runtime_checkable

import numpy as np

from amot_mj.policies.source import rule


@runtime_checkable
class ExecutorPolicy(Protocol):
    """Turns each camera toward the targets assigned to it.

    ``act(rp, assignment)``: rp (n, m, 3) float32 encoded relative positions (see
    `MultiCameraEnv`), assignment (n, m) bool -> (n,) int actions in 0..8. A camera with no
    assigned target holds still (action 4).
    """

    def reset(self, seed: int | None = None) -> None:
        """Clear internal state at the start of an episode (``seed``: the episode's seed, if
        any)."""

    def act(self, rp: np.ndarray, assignment: np.ndarray) -> np.ndarray:
        """Actions (n,) in 0..8 for rp (n, m, 3) encoded relative positions and assignment (n, m)
        bool."""


class Policy:
    """A controller for every camera of a `MultiCameraEnv`.

    Subclasses implement `act_array` (or `act`). Optional hooks: `assignment` (the target
    assignment behind the last action, for methods that have one) and `step_metrics` (metrics
    that replace the environment's, used by the Oracle ceiling).
    """

    name = "policy"
    # what the policy acts with (`amot_mj.policies.source`): a rule unless trained weights load
    source: dict = rule()

    def __init__(self, env):
        self.env = env
        self.agents = list(env.possible_agents)

    def reset(self, seed: int | None = None) -> None:
        """Clear internal state at the start of an episode."""

    def act_array(self, observations: dict) -> np.ndarray:
        """Actions (n,) in 0..8, one per camera in agent order, for the live agents'
        ``observations`` ({agent: (3m,) float32}); subclasses implement it."""
        raise NotImplementedError

    def act(self, observations: dict) -> dict:
        """Observations of the live agents -> {agent: action in 0..8}."""
        arr = self.act_array(observations)
        return {a: int(arr[i]) for i, a in enumerate(self.agents) if a in observations}

    def assignment(self) -> np.ndarray | None:
        """The (n, m) bool target assignment behind the last action, or None for methods without
        one."""
        return None

    def step_metrics(self) -> dict | None:
        """Metrics that replace the environment's for the last step (the Oracle ceiling's), or None
        to use the environment's."""
        return None

    def step_sensing(self):
        """None, or (cam_xpos (n, 3), cam_xmat (n, 9), covered (n, m)) the policy senses from
        when that is not the environment's cameras (the Oracle's best poses)."""
        return None


def stack_observations(agents, observations: dict) -> np.ndarray:
    """{agent: (3 m,)} -> (n, 3 m) float32 in agent order."""
    return np.stack([observations[a] for a in agents]).astype(np.float32)
