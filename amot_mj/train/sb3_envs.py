"""SB3 `DummyVecEnv`s whose copies' simulations step as one batch: `ExecutorVecEnv` (phase 1)
and `CoordinatorVecEnv` (phase 2).

`DummyVecEnv` steps its copies one by one, and most of each copy's step is NumPy calls on
arrays of a few numbers (the setpoint grid, the target walk, the sensing) plus a deep copy of the
infos. Here one `amot_mj.sim.world.World` over the copies' simulations steps and senses all E
copies at once, and each
copy's own environment does the rest: it validates its action before (``begin_step`` /
``begin_decision``) and computes its reward, observation and info after (``end_step`` /
``end_decision``), with the very functions its ``step`` uses. So observations, rewards, dones
and infos equal DummyVecEnv's bit for bit, resets go through each copy's own ``reset``, and a
training run gives the same weights either way (tests/test_batch.py).

The coordinator's executors still act copy by copy: batching their networks over copies would
change their float32 rounding.
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np
from stable_baselines3.common.vec_env import DummyVecEnv

from amot_mj.encoding import encode_rp
from amot_mj.envs.coordinator import CoordinatorEnv
from amot_mj.envs.executor import ExecutorEnv
from amot_mj.sim.world import World

__all__ = ["CoordinatorVecEnv", "ExecutorVecEnv"]


class _BatchedVecEnv(DummyVecEnv):
    """Bare copies of one environment class and config, one World over their simulations,
    and DummyVecEnv's bookkeeping of a finished step."""

    env_class: type = object
    shared = {"config": "cfg"}  # what the copies must share: name in messages -> attribute

    def __init__(self, env_fns: list[Callable]):
        super().__init__(env_fns)
        name = self.env_class.__name__
        for e in self.envs:
            if not isinstance(e, self.env_class):
                raise TypeError(f"{type(self).__name__} steps bare {name} copies, got "
                                f"{type(e).__name__} (a wrapper's step would be bypassed); use "
                                "DummyVecEnv for other environments or wrapped ones")
        first = self.envs[0]
        if any(getattr(e, a) != getattr(first, a) for e in self.envs for a in self.shared.values()):
            raise ValueError(f"{type(self).__name__}'s copies must share one "
                             + " and ".join(self.shared))
        self.cfg = first.cfg
        self.world = World.join([e.sim for e in self.envs])

    def _finish(self, results):
        """DummyVecEnv.step_wait's bookkeeping of each copy's (obs, reward, terminated,
        truncated, info): auto-reset with ``terminal_observation``, the buffers."""
        infos = []
        for i, (obs, reward, terminated, truncated, info) in enumerate(results):
            done = terminated or truncated
            info["TimeLimit.truncated"] = truncated and not terminated
            if done:
                info["terminal_observation"] = obs
                obs, self.reset_infos[i] = self.envs[i].reset()
            self.buf_rews[i], self.buf_dones[i] = reward, done
            self._save_obs(i, obs)
            infos.append(info)
        return self._obs_from_buf(), np.copy(self.buf_rews), np.copy(self.buf_dones), infos


class ExecutorVecEnv(_BatchedVecEnv):
    """E copies of `ExecutorEnv` (one config and k) in this process, stepped as a batch."""

    env_class = ExecutorEnv
    shared = {"config": "cfg", "k": "k"}

    def step_wait(self):
        """Step every copy's camera with its pending action in one batched physics step.

        Returns:
            SB3's ``(obs (E, 3k), rewards (E,), dones (E,), infos)``, a finished copy reset
            (its last observation in ``info["terminal_observation"]``).
        """
        envs = self.envs
        acts = np.array([[e.begin_step(a)] for e, a in zip(envs, self.actions, strict=True)])
        moved = self.world.step(acts)[:, 0]
        g = self.world.observe()
        rp = encode_rp(self.cfg, g)
        return self._finish([e.end_step(g.world(i), rp[i], int(moved[i]))
                             for i, e in enumerate(envs)])


class CoordinatorVecEnv(_BatchedVecEnv):
    """E copies of `CoordinatorEnv` (one config) in this process: every control step of a
    decision's period steps all copies' simulations together. Copies whose open periods differ
    in length (one was reset by hand mid-episode) are stepped one by one, as DummyVecEnv would."""

    env_class = CoordinatorEnv

    def step_wait(self):
        """One coordinator decision in every copy: the assignments, then the period's control steps
        batched over copies (copies out of step are stepped one by one).

        Returns:
            SB3's ``(obs (E, 3nm), rewards (E,), dones (E,), infos)``, a finished copy reset (its
            last observation in ``info["terminal_observation"]``).
        """
        envs = self.envs
        if len({e.sim.t for e in envs}) > 1:  # out of step: one by one, as DummyVecEnv
            return super().step_wait()
        assignments = [e.begin_decision(a) for e, a in zip(envs, self.actions, strict=True)]
        for _ in range(envs[0].period_steps()):
            self.world.step(np.stack([e.executor_actions(asg)
                                      for e, asg in zip(envs, assignments, strict=True)]))
            g = self.world.observe()
            rp = encode_rp(self.cfg, g)
            for i, e in enumerate(envs):
                e.record(g.world(i), rp[i])
        return self._finish([e.end_decision() for e in envs])
