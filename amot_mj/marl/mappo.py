"""MAPPO (Yu et al. 2022) on MultiCameraEnv, in one file.

One actor shared by every camera, fed its local observation and a one-hot of its index; one
centralised critic on the global state S; GAE; the clipped PPO objective; value normalisation
(running mean / std of the returns); E environment copies in process.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np
import torch
from torch import nn

from amot_mj.config import Config
from amot_mj.marl.common import (
    Progress,
    begin_training,
    checkpoint_errors,
    finish_training,
    gae,
    save_checkpoint,
)
from amot_mj.marl.nets import MAPPOActor, MAPPOPolicy, mlp

__all__ = ["MAPPOAgent", "MAPPOConfig", "MAPPOPolicy", "train_mappo"]


@dataclass
class MAPPOConfig:
    total_steps: int = 500_000  # environment control steps (all copies together)
    n_envs: int = 8
    rollout: int = 100  # steps per copy per update
    epochs: int = 5
    minibatches: int = 4
    lr: float = 5e-4
    gamma: float = 0.95
    gae_lambda: float = 0.95
    clip: float = 0.2
    ent_coef: float = 0.01
    vf_coef: float = 1.0
    max_grad_norm: float = 0.5
    hidden: int = 64
    seed: int = 0
    checkpoint_every: int = 50_000


class RunningNorm:
    """Running mean / variance of a scalar stream (value normalisation)."""

    def __init__(self):
        self.mean, self.var, self.count = 0.0, 1.0, 1e-4

    def update(self, x: np.ndarray) -> None:
        m, v, c = float(x.mean()), float(x.var()), x.size
        delta, tot = m - self.mean, self.count + c
        self.mean += delta * c / tot
        self.var = (self.var * self.count + v * c + delta ** 2 * self.count * c / tot) / tot
        self.count = tot

    @property
    def std(self) -> float:
        return float(np.sqrt(self.var) + 1e-8)

    def state(self) -> dict:
        return {"mean": self.mean, "var": self.var, "count": self.count}

    def load(self, d: dict) -> None:
        self.mean, self.var, self.count = d["mean"], d["var"], d["count"]


class MAPPOAgent(nn.Module):
    def __init__(self, n: int, m: int, hidden: int = 64):
        super().__init__()
        self.n, self.m, self.hidden = n, m, hidden
        self.actor = MAPPOActor(n, m, hidden)
        self.critic = mlp([3 * n * m, hidden, hidden, 1], out_gain=1.0)
        self.register_buffer("ids", torch.eye(n))

    def logits(self, obs: torch.Tensor) -> torch.Tensor:
        """obs (..., n, 3m) -> logits (..., n, 9)."""
        ids = self.ids.expand(*obs.shape[:-2], self.n, self.n)
        return self.actor(torch.cat([obs, ids], dim=-1))

    def value(self, state: torch.Tensor) -> torch.Tensor:
        return self.critic(state).squeeze(-1)


def train_mappo(cfg: Config, run_dir: Path, hp: MAPPOConfig, resume: bool = False,
                progress: bool = True, stop_after: int | None = None, backend: str = "native",
                device: str = "cpu") -> dict:
    """``backend="warp"``: the ``hp.n_envs`` copies are MuJoCo Warp worlds on ``device``
    (`amot_mj.batched`)."""
    run_dir, ckpt, vec = begin_training("mappo", cfg, run_dir, hp, resume,
                                        ("agent", "optimizer", "value_norm", "rng"),
                                        backend=backend, device=device)
    n, m, E, T = vec.n, vec.m, hp.n_envs, hp.rollout
    agent = MAPPOAgent(n, m, hp.hidden)
    opt = torch.optim.Adam(agent.parameters(), lr=hp.lr, eps=1e-5)
    vnorm = RunningNorm()
    steps, wall0 = 0, 0.0
    rng = torch.Generator().manual_seed(hp.seed)
    if ckpt is not None:
        with checkpoint_errors(run_dir):
            agent.load_state_dict(ckpt["agent"])
            opt.load_state_dict(ckpt["optimizer"])
            vnorm.load(ckpt["value_norm"])
            steps, wall0 = int(ckpt["steps"]), float(ckpt["wall_s"])
            rng.set_state(ckpt["rng"])
            vec.episodes = int(ckpt["episodes"])
    prog = Progress(run_dir, hp.total_steps, steps, wall0, progress)
    obs, state = vec.reset()
    last_ckpt, new = steps, 0
    limit = hp.total_steps if stop_after is None else min(hp.total_steps, steps + stop_after)

    def checkpoint():
        save_checkpoint(run_dir, {"agent": agent.state_dict(), "optimizer": opt.state_dict(),
                                  "value_norm": vnorm.state(), "rng": rng.get_state(),
                                  "episodes": vec.episodes}, steps, prog.wall_s())

    while steps < limit:
        b_obs = np.zeros((T, E, n, 3 * m), np.float32)
        b_state = np.zeros((T, E, 3 * n * m), np.float32)
        b_act = np.zeros((T, E, n), np.int64)
        b_logp = np.zeros((T, E, n), np.float32)
        b_rew = np.zeros((T, E), np.float32)
        b_done = np.zeros((T, E), np.float32)
        b_val = np.zeros((T + 1, E), np.float32)
        b_boot = np.zeros((T, E), np.float32)  # V(state the episode was cut at), where done
        for t in range(T):
            with torch.no_grad():
                lg = agent.logits(torch.as_tensor(obs))
                dist = torch.distributions.Categorical(logits=lg)
                u = torch.rand(lg.shape[:-1], generator=rng)
                act = (torch.softmax(lg, -1).cumsum(-1) < u[..., None]).sum(-1).clamp(max=8)
                b_logp[t] = dist.log_prob(act).numpy()
                b_val[t] = agent.value(torch.as_tensor(state)).numpy() * vnorm.std + vnorm.mean
            b_obs[t], b_state[t], b_act[t] = obs, state, act.numpy()
            obs, state, rew, done, finished, (_, final_state) = vec.step(b_act[t])
            b_rew[t], b_done[t] = rew, done
            if done.any():
                with torch.no_grad():
                    v = agent.value(torch.as_tensor(final_state)).numpy() * vnorm.std + vnorm.mean
                b_boot[t] = np.where(done, v, 0.0)
            steps += E
            new += E
            prog.episodes(steps, finished)
        with torch.no_grad():
            b_val[T] = agent.value(torch.as_tensor(state)).numpy() * vnorm.std + vnorm.mean
        # Episodes end only by truncation: bootstrap from the value of the state they were cut at.
        adv = gae(b_rew, b_val, b_done, b_boot, hp.gamma, hp.gae_lambda)
        ret = adv + b_val[:T]
        vnorm.update(ret)
        f_obs = torch.as_tensor(b_obs.reshape(T * E, n, 3 * m))
        f_state = torch.as_tensor(b_state.reshape(T * E, -1))
        f_act = torch.as_tensor(b_act.reshape(T * E, n))
        f_logp = torch.as_tensor(b_logp.reshape(T * E, n))
        f_adv = torch.as_tensor(adv.reshape(T * E))
        f_ret = torch.as_tensor((ret.reshape(T * E) - vnorm.mean) / vnorm.std)
        idx = np.arange(T * E)
        np_rng = np.random.default_rng(int(torch.randint(0, 2**31 - 1, (1,), generator=rng)))
        for _ in range(hp.epochs):
            np_rng.shuffle(idx)
            for mb in np.array_split(idx, hp.minibatches):
                mb_t = torch.as_tensor(mb)
                lg = agent.logits(f_obs[mb_t])
                dist = torch.distributions.Categorical(logits=lg)
                logp = dist.log_prob(f_act[mb_t])
                a = f_adv[mb_t]
                a = ((a - a.mean()) / (a.std() + 1e-8))[:, None]
                ratio = torch.exp(logp - f_logp[mb_t])
                pg = -torch.min(ratio * a, ratio.clamp(1 - hp.clip, 1 + hp.clip) * a).mean()
                v_loss = ((agent.value(f_state[mb_t]) - f_ret[mb_t]) ** 2).mean()
                ent = dist.entropy().mean()
                loss = pg + hp.vf_coef * v_loss - hp.ent_coef * ent
                opt.zero_grad()
                loss.backward()
                nn.utils.clip_grad_norm_(agent.parameters(), hp.max_grad_norm)
                opt.step()
        prog.update(steps, {"train/policy_loss": pg.item(), "train/value_loss": v_loss.item(),
                            "train/entropy": ent.item()})
        if steps - last_ckpt >= hp.checkpoint_every:
            last_ckpt = steps
            checkpoint()
    checkpoint()
    return finish_training("mappo", cfg, run_dir, hp, prog, vec, {"actor": agent.actor.state_dict()}, steps, new)
