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
    assigned target holds still (action 4). A protocol is a type to check against
    (``isinstance``), not a class to instantiate: an implementation's constructor has its own
    arguments.
    """

    def reset(self, seed: int | None = None) -> None:
        """Clear internal state at the start of an episode.

        Args:
            seed: The episode's seed, or None for none.
        """

    def act(self, rp: np.ndarray, assignment: np.ndarray) -> np.ndarray:
        """The cameras' actions toward their assigned targets.

        Args:
            rp: (n, m, 3) float32 encoded relative positions of every target to every camera (see
                `MultiCameraEnv`).
            assignment: (n, m) bool: camera i should cover target j.

        Returns:
            (n,) int actions in 0..8; a camera with no assigned target holds still (action 4).
        """


class Policy:
    """A controller for every camera of a `MultiCameraEnv`.

    Subclasses implement `act_array` (or `act`). Optional hooks: `assignment` (the target
    assignment behind the last action, for methods that have one) and `step_metrics` (metrics
    that replace the environment's, used by the Oracle ceiling).

    Args:
        env: The `MultiCameraEnv` the policy acts on; its ``possible_agents`` fix the cameras'
            order (``agents``).
    """

    name = "policy"
    # what the policy acts with (`amot_mj.policies.source`): a rule unless trained weights load
    source: dict = rule()

    def __init__(self, env):
        self.env = env
        self.agents = list(env.possible_agents)

    def reset(self, seed: int | None = None) -> None:
        """Clear internal state at the start of an episode.

        Args:
            seed: The episode's seed, or None for none; unused by policies without randomness.
        """

    def act_array(self, observations: dict) -> np.ndarray:
        """The actions of every camera for the live agents' observations; subclasses implement it.

        Args:
            observations: {agent: (3m,) float32 observation} of the live agents.

        Returns:
            (n,) int actions in 0..8, one per camera in agent order.
        """
        raise NotImplementedError

    def act(self, observations: dict) -> dict:
        """The live agents' actions, from `act_array`.

        Args:
            observations: {agent: (3m,) float32 observation} of the live agents.

        Returns:
            {agent: int action in 0..8} for the agents in ``observations``.
        """
        arr = self.act_array(observations)
        return {a: int(arr[i]) for i, a in enumerate(self.agents) if a in observations}

    def assignment(self) -> np.ndarray | None:
        """The target assignment behind the last action.

        Returns:
            (n, m) bool (camera i should cover target j), or None for methods without one (this
            default).
        """
        return None

    def step_metrics(self) -> dict | None:
        """Metrics that replace the environment's for the last step (the Oracle ceiling's).

        Returns:
            {metric name: float}, or None (this default) to use the environment's.
        """
        return None

    def step_sensing(self):
        """The cameras the policy senses from, when they are not the environment's (the Oracle's
        best poses).

        Returns:
            None (this default: the environment's cameras), or (cam_xpos (n, 3) world positions,
            cam_xmat (n, 9) flattened rotation matrices, covered (n, m) bool).
        """
        return None


def stack_observations(agents, observations: dict, m: int | None = None) -> np.ndarray:
    """Stack per-agent observations into one array.

    Args:
        agents: The agents' names, in the order of the rows.
        observations: {agent: (3 m,) observation}; without ``m`` it must hold every agent in
            ``agents``.
        m: The targets: each row is then the agent's rp features of every target (an
            observation with a fourth, presence, feature per target, as under layouts and
            events, loses it), and an agent missing from ``observations`` (a camera that
            failed) gets a row of zeros, as an absent camera's features are.

    Returns:
        (n, 3 m) float32, one row per agent in ``agents``' order.
    """
    if m is None:
        return np.stack([observations[a] for a in agents]).astype(np.float32)
    out = np.zeros((len(agents), 3 * m), dtype=np.float32)
    for i, a in enumerate(agents):
        if a in observations:
            out[i] = np.asarray(observations[a], dtype=np.float32).reshape(m, -1)[:, :3].ravel()
    return out
