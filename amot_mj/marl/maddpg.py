"""MADDPG (Lowe et al. 2017) for discrete actions, in one file.

Per-camera actors (separate weights, evaluated together as one batched layer stack) output 9
logits; the Gumbel-softmax (straight-through, hard) makes their actions differentiable. Each
camera has a centralised critic Q_i(all observations, all one-hot actions); the critics share
one network told which camera it judges by a one-hot. Replay buffer, Polyak target networks.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np
import torch
import torch.nn.functional as F
from torch import nn

from amot_mj.config import Config
from amot_mj.envs.team_vector import episode_ends
from amot_mj.errors import ConfigError
from amot_mj.locks import holds_run
from amot_mj.marl.common import (
    Progress,
    begin_training,
    check_fields,
    checkpoint_errors,
    finish_training,
    make_validator,
    save_checkpoint,
)
from amot_mj.policies.networks import BatchedActors, MADDPGPolicy, mlp
from amot_mj.runtime.stop import stop_requested

__all__ = ["BatchedActors", "MADDPGConfig", "MADDPGPolicy", "train_maddpg"]


@dataclass
class MADDPGConfig:
    """MADDPG's hyperparameters; steps count environment control steps of all copies together."""
    total_steps: int = 500_000  # environment control steps (all copies together)
    n_envs: int = 8
    buffer_size: int = 200_000  # transitions (one per environment copy per step)
    batch_size: int = 256
    learning_starts: int = 5_000
    train_every: int = 4  # vector steps between gradient updates
    gradient_steps: int = 1
    actor_lr: float = 5e-4
    critic_lr: float = 1e-3
    gamma: float = 0.95
    tau: float = 0.01
    temperature: float = 1.0  # Gumbel-softmax temperature
    explore_eps: float = 0.1  # probability of a uniform random action while collecting
    hidden: int = 64
    seed: int = 0
    checkpoint_every: int = 50_000
    eval_every: int = 0  # control steps between best-checkpoint validations (0: none)
    eval_episodes: int = 10

    def __post_init__(self):
        check_fields(self, counts=("total_steps", "n_envs", "buffer_size", "batch_size",
                                   "train_every", "gradient_steps", "hidden", "checkpoint_every",
                                   "eval_episodes"),
                     open_unit=("actor_lr", "critic_lr"), unit=("gamma", "tau"),
                     fractions=("explore_eps",), nonnegative=("learning_starts", "eval_every"),
                     positive=("temperature",))


class Critic(nn.Module):
    """Q_i(o_1..o_n, a_1..a_n) for every i at once: input (all obs, all one-hot actions, id_i)."""

    def __init__(self, n: int, m: int, hidden: int = 128):
        super().__init__()
        self.n = n
        self.net = mlp([n * 3 * m + n * 9 + n, hidden, hidden, 1], act=nn.ReLU)
        self.register_buffer("ids", torch.eye(n))

    def forward(self, obs: torch.Tensor, act_onehot: torch.Tensor) -> torch.Tensor:
        """obs (B, n, 3m), act_onehot (B, n, 9) -> Q_i for every i, (B, n)."""
        return self.each(obs, act_onehot[:, None].expand(-1, self.n, -1, -1))

    def each(self, obs: torch.Tensor, joint_actions: torch.Tensor) -> torch.Tensor:
        """Q_i(o, joint_actions[:, i]) for every i: joint_actions (B, n, n, 9) -> (B, n)."""
        b = obs.shape[0]
        o = obs.reshape(b, 1, -1).expand(-1, self.n, -1)
        x = torch.cat([o, joint_actions.reshape(b, self.n, -1), self.ids.expand(b, -1, -1)], -1)
        return self.net(x).squeeze(-1)


def polyak(target: nn.Module, source: nn.Module, tau: float) -> None:
    with torch.no_grad():
        for t, s in zip(target.parameters(), source.parameters(), strict=True):
            t.mul_(1 - tau).add_(s, alpha=tau)


@holds_run
def train_maddpg(cfg: Config, run_dir: Path, hp: MADDPGConfig, resume: bool = False,
                 progress: bool = True, stop_after: int | None = None, workers: int = 0,
                 batch: bool = True) -> dict:
    """Train MADDPG on ``cfg`` into ``run_dir`` (``resume``: continue from its checkpoint).

    Collects ``hp.total_steps`` control steps over ``hp.n_envs`` copies (in ``workers`` processes
    when >= 1; ``batch`` steps in-process copies as one batch), with checkpoints, optional
    validation of the best model and a progress log; ``stop_after`` ends the call after that many
    new steps (the run can be resumed). Exports ``final/policy.{pt,json}`` and returns the run's
    summary.

    Args:
        cfg: The preset's config.
        run_dir: The run folder (locked while it trains).
        hp: The hyperparameters; a resumed run must keep them (``total_steps`` aside).
        resume: Continue the run from its latest checkpoint (the replay buffer refills).
        progress: Show a progress bar.
        stop_after: Stop after that many new control steps; None: run to ``hp.total_steps``.
        workers: Processes that step the copies (the same numbers); 0: all in this process.
        batch: Step the in-process copies as one batch (the same numbers as one by one,
            faster); False: one by one.

    Returns:
        The summary: ``num_timesteps``, ``env_steps``, ``new_steps``, ``wall_s``,
        ``steps_per_s``, ``recent_vdm2c``, ``best_score`` (the best validation VDM2C).
    """
    if cfg.layout is not None:  # the copies take one, but MADDPG's actors are per camera
        raise ConfigError("MADDPG trains one actor per camera of one fixed layout; a layout "
                          "distribution (config field layout) trains the MAPPO generalist "
                          "(train_mappo); set layout: null")
    run_dir, ckpt, vec = begin_training("maddpg", cfg, run_dir, hp, resume,
                                        ("actors", "critic", "actors_t", "critic_t", "opt_a",
                                         "opt_c"), workers=workers, batch=batch)
    n, m, E = vec.n, vec.m, hp.n_envs
    d = 3 * m
    actors, critic = BatchedActors(n, d, hp.hidden), Critic(n, m, 2 * hp.hidden)
    actors_t, critic_t = BatchedActors(n, d, hp.hidden), Critic(n, m, 2 * hp.hidden)
    actors_t.load_state_dict(actors.state_dict())
    critic_t.load_state_dict(critic.state_dict())
    opt_a = torch.optim.Adam(actors.parameters(), lr=hp.actor_lr)
    opt_c = torch.optim.Adam(critic.parameters(), lr=hp.critic_lr)
    N = hp.buffer_size
    buf = {"obs": np.zeros((N, n, d), np.float32), "act": np.zeros((N, n), np.int64),
           "rew": np.zeros(N, np.float32), "next": np.zeros((N, n, d), np.float32)}
    size = ptr = 0
    steps, wall0, vsteps = 0, 0.0, 0
    rng = np.random.default_rng(hp.seed)
    if ckpt is not None:
        with checkpoint_errors(run_dir):
            for mod, key in ((actors, "actors"), (critic, "critic"), (actors_t, "actors_t"),
                             (critic_t, "critic_t"), (opt_a, "opt_a"), (opt_c, "opt_c")):
                mod.load_state_dict(ckpt[key])
            steps, wall0 = int(ckpt["steps"]), float(ckpt["wall_s"])
            vec.episodes = int(ckpt["episodes"])
        rng = np.random.default_rng([hp.seed, steps])
        # the replay buffer is not checkpointed (hundreds of MB); it refills after resume
    prog = Progress(run_dir, hp.total_steps, steps, wall0, progress)
    validate = make_validator("maddpg", cfg, run_dir, hp, n, m,
                              lambda: MADDPGPolicy(actors, n, m),
                              lambda: {"actors": {k: v.detach().clone()
                                                  for k, v in actors.state_dict().items()}})
    obs, _ = vec.reset()
    last_ckpt, new = steps, 0
    limit = hp.total_steps if stop_after is None else min(hp.total_steps, steps + stop_after)

    def checkpoint():
        save_checkpoint(run_dir, {"actors": actors.state_dict(), "critic": critic.state_dict(),
                                  "actors_t": actors_t.state_dict(),
                                  "critic_t": critic_t.state_dict(), "opt_a": opt_a.state_dict(),
                                  "opt_c": opt_c.state_dict(), "episodes": vec.episodes},
                        steps, prog.wall_s())

    losses = {}
    while steps < limit and not stop_requested():
        with torch.no_grad():
            logits = actors(torch.as_tensor(obs)).numpy()
        g = rng.gumbel(size=logits.shape)
        act = (logits / hp.temperature + g).argmax(-1)
        explore = rng.random(act.shape) < hp.explore_eps
        act = np.where(explore, rng.integers(0, 9, act.shape), act)
        nobs, rewards, term, trunc, info = vec.step(act)
        rew, done, finished = rewards[:, 0], episode_ends(term, trunc), info["episodes"]
        final_obs = info["final_obs"]
        nxt = np.where(done[:, None, None], final_obs, nobs)
        idx = (ptr + np.arange(E)) % N
        buf["obs"][idx], buf["act"][idx], buf["rew"][idx], buf["next"][idx] = obs, act, rew, nxt
        ptr, size = (ptr + E) % N, min(size + E, N)
        obs = nobs
        steps += E
        new += E
        vsteps += 1
        prog.episodes(steps, finished)
        if size >= hp.learning_starts and vsteps % hp.train_every == 0:
            for _ in range(hp.gradient_steps):
                losses = _update(buf, size, rng, hp, actors, critic, actors_t, critic_t, opt_a, opt_c)
        if vsteps % 50 == 0:
            prog.update(steps, losses)
        if validate.crossed(steps - E, steps) and steps < hp.total_steps:
            validate(steps, prog)
            actors.train()
        if steps - last_ckpt >= hp.checkpoint_every:
            last_ckpt = steps
            checkpoint()
    if steps >= hp.total_steps:
        validate(steps, prog)  # the last weights are a candidate too
    checkpoint()
    res = finish_training("maddpg", cfg, run_dir, hp, prog, vec, {"actors": actors.state_dict()},
                          steps, new)
    res["best_score"] = validate.best
    return res


def _update(buf, size, rng, hp, actors, critic, actors_t, critic_t, opt_a, opt_c) -> dict:
    i = rng.integers(0, size, hp.batch_size)
    o, a = torch.as_tensor(buf["obs"][i]), torch.as_tensor(buf["act"][i])
    r, o2 = torch.as_tensor(buf["rew"][i]), torch.as_tensor(buf["next"][i])
    with torch.no_grad():  # time-limit truncation only: always bootstrap
        a2 = F.one_hot(actors_t(o2).argmax(-1), 9).float()
        y = r[:, None] + hp.gamma * critic_t(o2, a2)
    q = critic(o, F.one_hot(a, 9).float())
    c_loss = F.mse_loss(q, y)
    opt_c.zero_grad()
    c_loss.backward()
    nn.utils.clip_grad_norm_(critic.parameters(), 1.0)
    opt_c.step()
    # Actor i: replace a_i by its differentiable Gumbel-softmax sample; other actions from buffer.
    logits = actors(o)
    soft = F.gumbel_softmax(logits, tau=hp.temperature, hard=True)
    n = a.shape[1]
    onehot = F.one_hot(a, 9).float()
    eye = torch.eye(n)[None, :, :, None]  # (1, i, j, 1): agent i substitutes its own action
    joint = eye * soft[:, None] + (1 - eye) * onehot[:, None]  # (B, i, n, 9)
    critic.requires_grad_(False)  # the actors' loss needs the critic's input gradient only
    try:
        a_loss = -critic.each(o, joint).mean() + 1e-3 * (logits ** 2).mean()
        opt_a.zero_grad()
        a_loss.backward()
    finally:
        critic.requires_grad_(True)
    nn.utils.clip_grad_norm_(actors.parameters(), 1.0)
    opt_a.step()
    polyak(actors_t, actors, hp.tau)
    polyak(critic_t, critic, hp.tau)
    return {"train/critic_loss": c_loss.item(), "train/actor_loss": a_loss.item()}
