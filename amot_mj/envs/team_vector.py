"""The one batched contract of the multi-agent trainers: E copies of the camera team, in
PettingZoo's parallel API with the copies on a leading axis and the agents on the next.

``reset(seed=None) -> (obs, infos)`` and ``step(actions) -> (obs, rewards, terminations,
truncations, infos)``, as `pettingzoo.ParallelEnv`, with arrays in place of per-agent dicts:

- ``obs`` (E, n, 3 m) float32: each camera's encoded view of every target (`encode_rp`);
- ``actions`` (E, n) integers in 0..8, one per copy and camera;
- ``rewards`` (E, n): the team reward (the step's VDM2C), the same for every agent of a copy;
- ``terminations`` (E, n) bool: agents that ended (none: the trainers' arenas have no events);
- ``truncations`` (E, n) bool: every agent of a copy whose episode reached ``episode_steps``;
- ``infos``: ``state`` (E, 3 n m), the global state the centralised critics see; after a step
  also ``final_obs`` (E, n, 3 m) and ``final_state`` (E, 3 n m), the last observation and state
  of the copies whose episode ended (zeros elsewhere: what to bootstrap from), and
  ``episodes``, the (return, mean VDM2C) of every episode that ended, in copy order.

A copy whose episode ends is reset at once (auto-reset): the ``obs`` and ``state`` it returns
are its new episode's first. Arrays are NumPy's on the host (`amot_mj.marl.team_envs`) and
torch tensors on the device for MuJoCo Warp (`amot_mj.envs.warp_vec.BatchedVec`); `team_step`
builds the tuple for both.
"""

from __future__ import annotations

from amot_mj.geometry import namespace

__all__ = ["TeamVecEnv", "episode_ends", "team_step"]


class TeamVecEnv:
    """The contract (see the module doc). Subclasses set ``n_envs``, ``n`` and ``m`` and
    implement ``reset`` and ``step``."""

    n_envs: int
    n: int
    m: int

    @property
    def possible_agents(self) -> list[str]:
        """The agents' names, in the order of the agent axis (as `MultiCameraEnv`'s)."""
        return [f"cam{i}" for i in range(self.n)]

    def reset(self, seed: int | None = None):  # pragma: no cover - the contract
        """Start every copy's next episode: ``(obs (E, n, 3 m), {"state": (E, 3 n m)})``."""
        raise NotImplementedError

    def step(self, actions):  # pragma: no cover - the contract
        """One step of every copy: ``(obs, rewards, terminations, truncations, infos)``."""
        raise NotImplementedError

    def close(self) -> None:
        """Release what the copies hold (worker processes, where there are any)."""


def team_step(obs, state, reward, done, finished, final_obs, final_state) -> tuple:
    """The contract's ``step`` tuple from one step of the copies: ``reward`` (E,) and ``done``
    (E,) bool per copy, ``finished`` the ended episodes' (return, mean VDM2C), ``final_obs``
    and ``final_state`` (zeros for copies that did not end)."""
    xp = namespace(reward)
    n = obs.shape[1]
    rewards = xp.broadcast_to(reward[:, None], (len(reward), n))
    truncations = xp.broadcast_to(done[:, None], (len(done), n))
    terminations = xp.zeros_like(truncations)
    infos = {"state": state, "final_obs": final_obs, "final_state": final_state,
             "episodes": finished}
    return obs, rewards, terminations, truncations, infos


def episode_ends(terminations, truncations):
    """(E,) bool: the copies whose episode ended on the step (every agent done)."""
    return (terminations | truncations).all(-1)
