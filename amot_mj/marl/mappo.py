"""MAPPO (Yu et al. 2022) on MultiCameraEnv, in one file.

One actor shared by every camera, fed its local observation and a one-hot of its index; one
centralised critic on the global state S; GAE; the clipped PPO objective; value normalisation
(running mean / std of the returns); E environment copies in process. ``policy="entity"`` (and
every layout distribution) trains the generalist instead, whose weights fit any number of
cameras and targets (`amot_mj.marl.mappo_entity`).
"""

from __future__ import annotations

import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import torch
from torch import nn

from amot_mj.config import Config
from amot_mj.envs.team_vector import episode_ends
from amot_mj.errors import ConfigError
from amot_mj.io import atomic_write_json
from amot_mj.locks import holds_run
from amot_mj.marl.common import (
    Progress,
    RunningNorm,
    begin_training,
    check_fields,
    checkpoint_errors,
    finish_training,
    gae,
    make_validator,
    sample_actions,
    save_checkpoint,
)
from amot_mj.marl.mappo_entity import (
    EntityMAPPOAgent,
    checkpoint_episodes,
    policy_record,
    resolve_policy,
    rollout_entities,
)
from amot_mj.policies.networks import MAPPOActor, MAPPOPolicy, mlp
from amot_mj.runtime.stop import stop_requested
from amot_mj.train.cloning import BC_EVAL_EPISODES, BC_MAX_EPOCHS, BC_PATIENCE

__all__ = ["POLICIES", "MAPPOAgent", "MAPPOConfig", "MAPPOPolicy", "RunningNorm", "train_mappo"]

POLICIES = ("mlp", "entity")  # MAPPOConfig.policy


@dataclass
class MAPPOConfig:
    """MAPPO's hyperparameters; steps count environment control steps of all copies together,
    ``bc_*`` the optional imitation warm start from the scripted policy. ``policy``: ``"mlp"``
    (the paper's networks, one fixed layout) or ``"entity"`` (the generalist of
    `amot_mj.marl.mappo_entity`, taken for every layout distribution), whose attention has
    ``blocks`` blocks of ``heads`` heads (``hidden`` a multiple of ``heads``)."""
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
    eval_every: int = 0  # control steps between best-checkpoint validations (0: none)
    eval_episodes: int = 10
    bc_steps: int = 0  # demonstration control steps of the scripted policy (counted)
    bc_epochs: int = BC_MAX_EPOCHS  # the most; cloning stops when the held-out loss stops falling
    bc_patience: int = BC_PATIENCE  # epochs without a fall of the held-out loss
    bc_eval_episodes: int = BC_EVAL_EPISODES  # before-RL report of clone and teacher (0: none)
    bc_lr: float = 1e-3
    bc_noise: float = 0.3  # chance that a camera executes a random action (label: the teacher's)
    policy: str = "mlp"  # "mlp" (one layout) or "entity" (any layout: the generalist)
    blocks: int = 1  # the entity policy's attention blocks
    heads: int = 4  # the entity policy's attention heads
    critic_blocks: int | None = None  # the entity critic's blocks (None: blocks; 0: no attention)

    def __post_init__(self):
        if self.policy not in POLICIES:
            raise ConfigError(f"MAPPOConfig.policy = {self.policy!r:.40} is not one of "
                              f"{', '.join(POLICIES)}; give 'mlp' (one fixed layout) or "
                              "'entity' (any layout)")
        check_fields(self, counts=("total_steps", "n_envs", "rollout", "epochs", "minibatches",
                                   "hidden", "checkpoint_every", "eval_episodes", "bc_epochs",
                                   "bc_patience", "blocks", "heads"),
                     open_unit=("lr", "bc_lr", "clip"), unit=("gamma", "gae_lambda"),
                     fractions=("ent_coef", "bc_noise"),
                     nonnegative=("vf_coef", "max_grad_norm", "eval_every", "bc_steps",
                                  "bc_eval_episodes"))
        if self.minibatches > self.rollout * self.n_envs:
            raise ConfigError(f"MAPPOConfig.minibatches = {self.minibatches} exceeds the "
                              f"{self.rollout * self.n_envs} samples of a rollout (rollout x "
                              "n_envs); give fewer minibatches or a longer rollout")
        if self.critic_blocks is not None:
            from amot_mj.policies.limits import NETWORK_SIZES

            lo, hi = NETWORK_SIZES["critic_blocks"]
            if (isinstance(self.critic_blocks, bool) or not isinstance(self.critic_blocks, int)
                    or not lo <= self.critic_blocks <= hi):
                raise ConfigError(f"MAPPOConfig.critic_blocks = {self.critic_blocks!r} must be an "
                                  f"integer in [{lo}, {hi}] (0: the critic pools the pair "
                                  "embeddings without attention), or None for blocks")
        if self.policy == "entity" and self.hidden % self.heads:
            raise ConfigError(f"MAPPOConfig.hidden = {self.hidden} must be a multiple of heads = "
                              f"{self.heads} (each attention head takes hidden / heads of the "
                              "width); change either")
        if self.bc_steps >= self.total_steps:
            raise ConfigError(f"MAPPOConfig.bc_steps = {self.bc_steps} must be below total_steps "
                              f"= {self.total_steps} (the demonstrations count in the budget)")

    def recorded(self) -> dict:
        """The fields a run records (``config.json``'s ``hp``).

        Returns:
            {field: value}; the MLP policy's runs leave the entity policy's fields out, as
            they were recorded before it existed (so that those runs resume), and
            ``critic_blocks`` is left out where it is None (the critic has ``blocks``), as
            the entity runs before it recorded.
        """
        from dataclasses import asdict

        from amot_mj.marl.mappo_entity import ENTITY_FIELDS

        d = asdict(self)
        if self.critic_blocks is None:
            del d["critic_blocks"]
        return d if self.policy == "entity" else {k: v for k, v in d.items()
                                                  if k not in ENTITY_FIELDS}


class MAPPOAgent(nn.Module):
    """MAPPO's networks: the shared actor (local observation plus the camera's one-hot) and the
    centralised critic on the global state (3 n m).

    Args:
        n: Cameras.
        m: Targets.
        hidden: Width of the actor's and the critic's two hidden tanh layers.
    """
    def __init__(self, n: int, m: int, hidden: int = 64):
        super().__init__()
        self.n, self.m, self.hidden = n, m, hidden
        self.actor = MAPPOActor(n, m, hidden)
        self.critic = mlp([3 * n * m, hidden, hidden, 1], out_gain=1.0)
        self.register_buffer("ids", torch.eye(n))

    def logits(self, obs: torch.Tensor) -> torch.Tensor:
        """The shared actor's logits for every camera, its one-hot appended.

        Args:
            obs: (..., n, 3m) float32 local observations, camera i's in row i.

        Returns:
            (..., n, 9) logits.
        """
        ids = self.ids.expand(*obs.shape[:-2], self.n, self.n)
        return self.actor(torch.cat([obs, ids], dim=-1))

    def value(self, state: torch.Tensor) -> torch.Tensor:
        """The critic's value of the global state.

        Args:
            state: (..., 3 n m) float32 global states S.

        Returns:
            (...,) values, in the units of the normalised returns.
        """
        return self.critic(state).squeeze(-1)


def _rollout_native(agent, vec, vnorm, rng, T, obs, state, prog, steps):
    """T steps of the NumPy copies (`VecMultiCamera`) into NumPy buffers."""
    n, m, E = vec.n, vec.m, vec.n_envs
    b = {"obs": np.zeros((T, E, n, 3 * m), np.float32),
         "state": np.zeros((T, E, 3 * n * m), np.float32),
         "act": np.zeros((T, E, n), np.int64), "logp": np.zeros((T, E, n), np.float32),
         "rew": np.zeros((T, E), np.float32), "done": np.zeros((T, E), np.float32),
         "val": np.zeros((T + 1, E), np.float32),
         "boot": np.zeros((T, E), np.float32)}  # V(state the episode was cut at), where done
    for t in range(T):
        with torch.no_grad():
            act, logp = sample_actions(agent, torch.as_tensor(obs), rng)
            b["logp"][t] = logp.numpy()
            b["val"][t] = agent.value(torch.as_tensor(state)).numpy() * vnorm.std + vnorm.mean
        b["obs"][t], b["state"][t], b["act"][t] = obs, state, act.numpy()
        obs, rew, term, trunc, info = vec.step(b["act"][t])
        state, finished, final_state = info["state"], info["episodes"], info["final_state"]
        done = episode_ends(term, trunc)
        b["rew"][t], b["done"][t] = rew[:, 0], done
        if done.any():
            with torch.no_grad():
                v = agent.value(torch.as_tensor(final_state)).numpy() * vnorm.std + vnorm.mean
            b["boot"][t] = np.where(done, v, 0.0)
        steps += E
        prog.episodes(steps, finished)
    with torch.no_grad():
        b["val"][T] = agent.value(torch.as_tensor(state)).numpy() * vnorm.std + vnorm.mean
    return b, obs, state, steps


def _rollout_resident(agent, vec, vnorm, rng, T, obs, state, prog, steps):
    """T steps of the batched worlds (`amot_mj.envs.warp_vec.BatchedVec`) into torch buffers on their
    device: observations, actions and rewards never leave it."""
    n, m, E, dev = vec.n, vec.m, vec.n_envs, vec.device
    z = lambda *shape, dtype=torch.float32: torch.zeros(shape, dtype=dtype, device=dev)  # noqa: E731
    b = {"obs": z(T, E, n, 3 * m), "state": z(T, E, 3 * n * m), "act": z(T, E, n, dtype=torch.long),
         "logp": z(T, E, n), "rew": z(T, E), "done": z(T, E), "val": z(T + 1, E), "boot": z(T, E)}
    with torch.no_grad():
        for t in range(T):
            act, b["logp"][t] = sample_actions(agent, obs, rng)
            b["val"][t] = agent.value(state) * vnorm.std + vnorm.mean
            b["obs"][t], b["state"][t], b["act"][t] = obs, state, act
            obs, rew, term, trunc, info = vec.step(act)
            state, finished, final_state = info["state"], info["episodes"], info["final_state"]
            done = episode_ends(term, trunc)
            b["rew"][t], b["done"][t] = rew[:, 0], done
            if finished:
                v = agent.value(final_state) * vnorm.std + vnorm.mean
                b["boot"][t] = torch.where(done, v, torch.zeros_like(v))
            steps += E
            prog.episodes(steps, finished)
        b["val"][T] = agent.value(state) * vnorm.std + vnorm.mean
    return b, obs, state, steps


def _camera_mean(x: torch.Tensor, w: torch.Tensor | None) -> torch.Tensor:
    """The mean of x (B, n) over every camera, or over the present ones (weights w, 0 / 1)."""
    return x.mean() if w is None else (x * w).sum() / w.sum().clamp(min=1.0)


def _ppo_update(agent, opt, hp: MAPPOConfig, vnorm: RunningNorm, b: dict, rng, dev):
    """GAE, value-normalisation update and the clipped-PPO epochs on one rollout ``b`` (NumPy
    buffers, or torch buffers on ``dev``)."""
    T, E, n = b["act"].shape
    # Episodes end only by truncation: bootstrap from the value of the state they were cut at.
    adv = gae(b["rew"], b["val"], b["done"], b["boot"], hp.gamma, hp.gae_lambda)
    ret = adv + b["val"][:T]
    vnorm.update(ret if isinstance(ret, np.ndarray) else ret.cpu().numpy())
    t = lambda x, *shape: torch.as_tensor(x, device=dev).reshape(*shape)  # noqa: E731
    f_obs, f_state = (t(b[k], T * E, *b[k].shape[2:]) for k in ("obs", "state"))
    # the entity policy's present cameras: absent ones are out of the policy loss and entropy
    f_w = t(b["present"], T * E, n).float() if "present" in b else None
    f_act, f_logp = t(b["act"], T * E, n), t(b["logp"], T * E, n)
    f_adv = t(adv, T * E)
    f_ret = t((ret.reshape(T * E) - vnorm.mean) / vnorm.std, T * E)  # NumPy's arithmetic, natively
    idx = np.arange(T * E)
    np_rng = np.random.default_rng(int(torch.randint(0, 2**31 - 1, (1,), generator=rng,
                                                     device=rng.device)))
    for _ in range(hp.epochs):
        np_rng.shuffle(idx)
        for mb in np.array_split(idx, hp.minibatches):
            mb_t = torch.as_tensor(mb, device=dev)
            lg = agent.logits(f_obs[mb_t])
            dist = torch.distributions.Categorical(logits=lg)
            logp = dist.log_prob(f_act[mb_t])
            a = f_adv[mb_t]
            a = ((a - a.mean()) / (a.std() + 1e-8))[:, None]
            ratio = torch.exp(logp - f_logp[mb_t])
            w = None if f_w is None else f_w[mb_t]
            pg = -_camera_mean(torch.min(ratio * a, ratio.clamp(1 - hp.clip, 1 + hp.clip) * a), w)
            v_loss = ((agent.value(f_state[mb_t]) - f_ret[mb_t]) ** 2).mean()
            ent = _camera_mean(dist.entropy(), w)
            loss = pg + hp.vf_coef * v_loss - hp.ent_coef * ent
            opt.zero_grad()
            loss.backward()
            nn.utils.clip_grad_norm_(agent.parameters(), hp.max_grad_norm)
            opt.step()
    return {"train/policy_loss": pg.item(), "train/value_loss": v_loss.item(),
            "train/entropy": ent.item()}


@holds_run
def train_mappo(cfg: Config, run_dir: Path, hp: MAPPOConfig, resume: bool = False,
                progress: bool = True, stop_after: int | None = None, backend: str = "native",
                device: str = "cpu", workers: int = 0, batch: bool = True) -> dict:
    """Train (or resume) MAPPO; exports ``best/policy`` (by validation VDM2C) and
    ``final/policy``.

    Args:
        cfg: The preset's config.
        run_dir: The run folder (locked while it trains).
        hp: The hyperparameters; a resumed run must keep them (``total_steps`` aside).
        resume: Continue the run from its latest checkpoint.
        progress: Show a progress bar.
        stop_after: Stop after that many new control steps (for tests of interruption and
            resume); None: run to ``hp.total_steps``.
        backend: ``"warp"``: the ``hp.n_envs`` copies are MuJoCo Warp worlds on ``device``
            (`amot_mj.envs.warp`), and the whole loop (rollout buffers, GAE, networks,
            updates) stays on that device; ``"native"``: MultiCameraEnv copies, NumPy buffers.
        device: The warp backend's device (``"cpu"`` or ``"cuda"``).
        workers: Processes that step the native copies (`ShardedVecMultiCamera`, the same
            numbers); 0: all in this process.
        batch: Step the in-process native copies as one batch (the same numbers as one by
            one, faster); False: one by one.

    Returns:
        The summary: ``num_timesteps``, ``env_steps``, ``new_steps``, ``wall_s``,
        ``steps_per_s``, ``recent_vdm2c``, ``best_score`` (the best validation VDM2C), and
        ``bc_env_steps`` and ``bc`` (the cloning record, ``bc.json``) with imitation.
    """
    hp = resolve_policy(cfg, hp)  # a layout distribution takes the entity policy
    entity = hp.policy == "entity"
    if entity and (backend != "native" or workers):
        raise ConfigError("the entity policy (MAPPOConfig.policy='entity', which every layout "
                          "distribution takes) trains on in-process native copies; give "
                          "backend='native' and workers=0")
    run_dir, ckpt, vec = begin_training("mappo", cfg, run_dir, hp, resume,
                                        ("agent", "optimizer", "value_norm", "rng"),
                                        backend=backend, device=device, workers=workers,
                                        batch=batch, record=hp.recorded(), entities=entity)
    n, m = vec.n, vec.m
    resident = backend != "native"
    dev = vec.device if resident else torch.device("cpu")
    agent = (EntityMAPPOAgent(n, m, hp.hidden, hp.blocks, hp.heads, hp.critic_blocks) if entity
             else MAPPOAgent(n, m, hp.hidden)).to(dev)
    opt = torch.optim.Adam(agent.parameters(), lr=hp.lr, eps=1e-5)
    vnorm = RunningNorm()
    steps, wall0 = 0, 0.0
    rng = torch.Generator(device=dev).manual_seed(hp.seed)
    if ckpt is not None:
        with checkpoint_errors(run_dir):
            agent.load_state_dict(ckpt["agent"])
            opt.load_state_dict(ckpt["optimizer"])
            vnorm.load(ckpt["value_norm"])
            steps, wall0 = int(ckpt["steps"]), float(ckpt["wall_s"])
            rng.set_state(ckpt["rng"])
            vec.episodes = int(ckpt["episodes"])
    extra = policy_record(hp) if entity else None  # the policy description's class and sizes
    validate = make_validator("mappo", cfg, run_dir, hp, n, m,
                              lambda: MAPPOPolicy(agent.actor, n, m),
                              lambda: {"actor": {k: v.detach().cpu().clone()
                                                 for k, v in agent.actor.state_dict().items()}},
                              extra, agent.greedy if entity else None,
                              (lambda env: (env.entities(), env.sim.cams_present)) if entity
                              else None)
    if ckpt is None and hp.bc_steps:
        t_init = time.perf_counter()
        from amot_mj.marl.mappo_imitation import imitate

        init = imitate(cfg, agent, vnorm, hp, run_dir)
        steps = hp.bc_steps  # the demonstrations count toward the budget
        wall0 = init["init_wall_s"] = time.perf_counter() - t_init  # counted in the wall time
        atomic_write_json(run_dir / "init.json", init)
    prog = Progress(run_dir, hp.total_steps, steps, wall0, progress)
    if ckpt is None and hp.bc_steps:
        validate(steps, prog)  # the cloned policy is a candidate, as for every imitation variant
    obs, info = vec.reset()
    state = info["state"]
    if entity:  # the entity rollout carries the copies' grids and present cameras instead
        obs, state = info["entities"], info["present"]
    first = steps
    last_ckpt = steps
    limit = hp.total_steps if stop_after is None else min(hp.total_steps, steps + stop_after)
    rollout = rollout_entities if entity else _rollout_resident if resident else _rollout_native

    def checkpoint():
        save_checkpoint(run_dir, {"agent": agent.state_dict(), "optimizer": opt.state_dict(),
                                  "value_norm": vnorm.state(), "rng": rng.get_state(),
                                  "episodes": checkpoint_episodes(vec) if entity
                                  else vec.episodes}, steps, prog.wall_s())

    if ckpt is None and hp.bc_steps:
        checkpoint()  # a resume never repeats the imitation
    while steps < limit and not stop_requested():
        before = steps
        b, obs, state, steps = rollout(agent, vec, vnorm, rng, hp.rollout, obs, state, prog, steps)
        prog.update(steps, _ppo_update(agent, opt, hp, vnorm, b, rng, dev))
        if validate.crossed(before, steps) and steps < hp.total_steps:
            validate(steps, prog)
            agent.train()
        if steps - last_ckpt >= hp.checkpoint_every:
            last_ckpt = steps
            checkpoint()
    new = steps - first
    if steps >= hp.total_steps:
        validate(steps, prog)  # the last weights are a candidate too
    checkpoint()
    actor = {k: v.cpu() for k, v in agent.actor.state_dict().items()}
    res = finish_training("mappo", cfg, run_dir, hp, prog, vec, {"actor": actor}, steps, new,
                          extra)
    if hp.bc_steps:
        res["bc_env_steps"] = hp.bc_steps
        if (run_dir / "bc.json").is_file():  # the cloning record, resumed runs' too
            from amot_mj.io import read_json

            bc = res["bc"] = read_json(run_dir / "bc.json", "cloning record")
            res.update(bc_epochs_run=bc.get("epochs_run"), bc_epoch_kept=bc.get("epoch_kept"))
    res["best_score"] = validate.best
    return res
