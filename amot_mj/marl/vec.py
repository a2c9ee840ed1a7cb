"""E in-process copies of MultiCameraEnv stepped as arrays (no per-agent dicts), autoreset."""

from __future__ import annotations

import numpy as np

from amot_mj import seeds
from amot_mj.config import Config
from amot_mj.envs import MultiCameraEnv


class VecMultiCamera:
    """``reset() -> obs (E, n, 3m), state (E, 3nm)``; ``step(actions (E, n)) -> obs, state,
    reward (E,), done (E,), finished, final`` where done marks the last step of an episode
    (truncation); the copy is then reset at once and ``obs``/``state`` are the new episode's
    first, while ``final`` = (obs, state) of the step where the episode was cut (for
    bootstrapping; zeros for copies that did not finish), and ``finished`` lists (return,
    mean VDM2C) of the episodes that ended.

    Episode e of the run (counted over all copies) resets with
    ``amot_mj.seeds.training_seed(stream, seed, e)``: the run's own training block, disjoint
    from validation, evaluation and every other run."""

    def __init__(self, cfg: Config, n_envs: int, seed: int, stream: str = "mappo"):
        self.envs = [MultiCameraEnv(cfg) for _ in range(n_envs)]
        self.n, self.m = self.envs[0].sim.n, self.envs[0].sim.m
        self.seed, self.stream, self.episodes = seed, stream, 0
        seeds.training_block(stream, seed)  # a bad stream or seed fails here
        self.n_envs = n_envs
        self.ep_return = np.zeros(n_envs)
        self.ep_len = np.zeros(n_envs, dtype=np.int64)

    def _next_seed(self) -> int:
        s = seeds.training_seed(self.stream, self.seed, self.episodes)
        self.episodes += 1
        return s

    def _obs(self):
        rp = np.stack([e.rp for e in self.envs])  # (E, n, m, 3)
        return rp.reshape(self.n_envs, self.n, -1), rp.reshape(self.n_envs, -1)

    def reset(self):
        for e in self.envs:
            e.reset(seed=self._next_seed())
        return self._obs()

    def step(self, actions: np.ndarray):
        rewards = np.empty(self.n_envs)
        dones = np.zeros(self.n_envs, dtype=bool)
        finished = []
        for k, e in enumerate(self.envs):
            e.step_array(actions[k])
            rewards[k] = e.geometry.metrics["vdm2c"]
            if e.sim.t >= e.cfg.episode_steps:
                dones[k] = True
        self.ep_return += rewards
        self.ep_len += 1
        final_obs, final_state = self._obs()
        final_obs[~dones] = 0.0
        final_state[~dones] = 0.0
        for k in np.flatnonzero(dones):
            finished.append((float(self.ep_return[k]), float(self.ep_return[k] / self.ep_len[k])))
            self.ep_return[k], self.ep_len[k] = 0.0, 0
            self.envs[k].reset(seed=self._next_seed())
        obs, state = self._obs()
        return obs, state, rewards, dones, finished, (final_obs, final_state)
