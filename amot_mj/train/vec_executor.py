"""ExecutorVecEnv: SB3's `DummyVecEnv` over ExecutorEnv copies, stepped as one batch.

`DummyVecEnv` steps its copies one by one, and each `ExecutorEnv.step` spends most of its time
in NumPy calls on arrays of one camera and k targets (grid arithmetic, the target walk, the
geometry, the reward), plus DummyVecEnv's deep copy of the infos. Here those run once per
vectorised step over all E copies at once ((E, k) arrays); only what must touch each copy's
MuJoCo data stays in a loop: writing the servo setpoints and the targets, ``mj_step`` with the
substeps, the kinematics and reading the camera frames back.

Every number is the one `ExecutorEnv.step` computes (the same operations, elementwise, on the
same float64 values), the observations, rewards, dones and infos are equal to DummyVecEnv's bit
for bit, episode resets go through each copy's own `ExecutorEnv.reset` (its generator, its
mounts), and a target that reaches its waypoint draws the next one from its copy's generator
in the same order (tested: a training run gives the same weights either way).
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np
from stable_baselines3.common.vec_env import DummyVecEnv

from amot_mj import geometry
from amot_mj.encoding import check_action_array, rp_scales
from amot_mj.envs.common import readonly
from amot_mj.envs.executor import ExecutorEnv
from amot_mj.sim.batch import SimBatch, split

__all__ = ["ExecutorVecEnv"]


class ExecutorVecEnv(DummyVecEnv):
    """E copies of `ExecutorEnv` (same config and k) in this process, stepped as a batch.

    ``env_fns``: callables that each return an `ExecutorEnv` (as for DummyVecEnv). Reset,
    seeding, ``get_attr`` / ``env_method`` are DummyVecEnv's; `step_wait` is batched
    (`amot_mj.sim.batch.SimBatch`) and leaves every copy in the state its own ``step`` would
    (simulation, generator, ``geometry``).
    """

    def __init__(self, env_fns: list[Callable[[], ExecutorEnv]]):
        super().__init__(env_fns)
        envs = self.envs
        for e in envs:
            if not isinstance(e, ExecutorEnv):
                raise TypeError(f"ExecutorVecEnv steps bare ExecutorEnv copies, got "
                                f"{type(e).__name__} (a wrapper's step would be bypassed); use "
                                "DummyVecEnv for other environments or wrapped ones")
        first = envs[0]
        if any(e.cfg != first.cfg or e.k != first.k for e in envs):
            raise ValueError("ExecutorVecEnv's copies must share one config and k")
        self.batch = SimBatch([e.sim for e in envs])
        cfg = first.cfg
        self.cfg, self.k = cfg, first.k
        self._scales = rp_scales(cfg)
        self._alpha = tuple(cfg.executor_alpha * h for h in cfg.half_fov)

    def step_wait(self):
        E, k, cfg = self.num_envs, self.k, self.cfg
        for e in self.envs:
            if e.geometry is None or e.sim.t >= cfg.episode_steps:
                raise RuntimeError("step() called on a finished (or never reset) episode; "
                                   "call reset()")
        actions = check_action_array(np.asarray(self.actions).reshape(E), E)
        moved = self.batch.step(actions[:, None])[:, 0]
        g = self.batch.observe()
        obs = np.empty((E, 1, k, 3), dtype=np.float32)
        obs[..., 0] = g.yaw / self._scales[0]
        obs[..., 1] = g.pitch / self._scales[1]
        obs[..., 2] = g.dist / self._scales[2]
        obs = obs.reshape(E, 3 * k)
        # executor_reward, for every copy at once
        hx, hy = self._alpha
        r_h = geometry.angle_reward(g.yaw[:, 0], hx).mean(axis=-1)
        r_v = geometry.angle_reward(g.pitch[:, 0], hy).mean(axis=-1)
        r_cost = -cfg.beta * moved.astype(np.float64)
        reward = r_h + r_v + r_cost
        r_cover = None
        if cfg.executor_cover_bonus:
            r_cover = cfg.executor_cover_bonus * g.covered[:, 0].mean(axis=-1)
            reward = reward + r_cover
        n_cov = g.covered.sum(axis=(1, 2))
        names = list(g.metrics)
        metrics = [g.metrics[n].tolist() for n in names]
        dones = np.array([e.sim.t >= cfg.episode_steps for e in self.envs])
        infos = []
        for i in range(E):
            info = {"reward_h": float(r_h[i]), "reward_v": float(r_v[i]),
                    "reward_cost": float(r_cost[i])}
            if r_cover is not None:
                info["reward_cover"] = float(r_cover[i])
            for n, v in zip(names, metrics, strict=True):
                info[n] = v[i]
            info["coverage_matrix"] = readonly(g.covered[i].copy())
            info["n_covered"] = int(n_cov[i])
            info["TimeLimit.truncated"] = bool(dones[i])
            self.envs[i].geometry = split(g, i, {n: v[i] for n, v in zip(names, metrics,
                                                                          strict=True)})
            if dones[i]:
                info["terminal_observation"] = obs[i].copy()
                obs[i], self.reset_infos[i] = self.envs[i].reset()
            infos.append(info)
        self.buf_rews[:] = reward
        self.buf_dones[:] = dones
        self.buf_obs[None][:] = obs
        return self._obs_from_buf(), np.copy(self.buf_rews), np.copy(self.buf_dones), infos
