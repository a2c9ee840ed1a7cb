"""CoordinatorVecEnv: SB3's `DummyVecEnv` over CoordinatorEnv copies, their physics and sensing
stepped as one batch.

A coordinator decision runs ``coordinator_period`` control steps. Here every control step of
the period steps all E copies' simulations together (`amot_mj.sim.batch.SimBatch`: setpoints,
target walk and sensing in one set of NumPy calls) while each copy's executor still acts on its
own state, one copy at a time, exactly as in `CoordinatorEnv.step` (batching the executors'
networks over copies would change their float32 rounding). The decision is opened and closed
by each copy's own `CoordinatorEnv.begin_decision` / `end_decision`, so rewards, infos and
observations are DummyVecEnv's bit for bit (tested: a training run gives the same weights).
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np
from stable_baselines3.common.vec_env import DummyVecEnv

from amot_mj.encoding import encode_rp
from amot_mj.envs.coordinator import CoordinatorEnv
from amot_mj.sim.batch import SimBatch, split

__all__ = ["CoordinatorVecEnv"]


class CoordinatorVecEnv(DummyVecEnv):
    """E copies of `CoordinatorEnv` (one config) in this process; see the module docstring.

    Copies whose open periods differ in length (one was reset by hand mid-episode) are stepped
    one by one instead, as DummyVecEnv would."""

    def __init__(self, env_fns: list[Callable[[], CoordinatorEnv]]):
        super().__init__(env_fns)
        for e in self.envs:
            if not isinstance(e, CoordinatorEnv):
                raise TypeError(f"CoordinatorVecEnv steps bare CoordinatorEnv copies, got "
                                f"{type(e).__name__} (a wrapper's step would be bypassed); use "
                                "DummyVecEnv for other environments or wrapped ones")
        self.cfg = self.envs[0].cfg
        if any(e.cfg != self.cfg for e in self.envs):
            raise ValueError("CoordinatorVecEnv's copies must share one config")
        self.batch = SimBatch([e.sim for e in self.envs])

    def step_wait(self):
        envs, cfg = self.envs, self.cfg
        if len({e.sim.t for e in envs}) > 1:  # out of step: one by one, as DummyVecEnv
            return super().step_wait()
        assignments = [e.begin_decision(a) for e, a in zip(envs, self.actions, strict=True)]
        for _ in range(envs[0].period_steps()):
            acts = np.stack([e.executor_actions(g) for e, g in zip(envs, assignments,
                                                                   strict=True)])
            self.batch.step(acts)
            g = self.batch.observe()
            rp = encode_rp(cfg, g)
            for i, e in enumerate(envs):
                e.record(split(g, i), rp[i])
        infos = []
        for i, e in enumerate(envs):
            obs, reward, terminated, truncated, info = e.end_decision()
            done = terminated or truncated
            info["TimeLimit.truncated"] = truncated and not terminated
            if done:
                info["terminal_observation"] = obs
                obs, self.reset_infos[i] = e.reset()
            self.buf_rews[i], self.buf_dones[i] = reward, done
            self._save_obs(i, obs)
            infos.append(info)
        return self._obs_from_buf(), np.copy(self.buf_rews), np.copy(self.buf_dones), infos
