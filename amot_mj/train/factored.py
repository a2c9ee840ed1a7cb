"""PPO for the coordinator with per-target credit assignment (``credit: per-target``).

Eq. 1's reward is a mean over targets: r = mean_j r_j, with r_j the period mean of target j's
score s_j (`CoordinatorEnv` reports r_j as ``info["target_reward"]``). The joint PPO of SB3 gives
every one of the n m assignment bits the same advantage, built from r: the bit g_ij learns from
the noise of every other target. Here a critic estimates one value per target, V_j(S), GAE runs
per target on r_j, and bit g_ij's clipped surrogate uses target j's advantage A_j. This is still
the paper's recipe (a coordinator trained by RL on eq. 1 over frozen executors); only the
estimator of the policy gradient changes. It is biased where assigning j to camera i changes how
camera i tracks its other targets (those effects reach A_j' only through target j''s own critic
targets), and it is much less noisy.

The actor is the same `PairwiseCoordinatorPolicy` as the joint PPO's, so the exported policy
loads, evaluates and ships exactly like one trained by SB3 (its own SB3 value head is unused).
"""

from __future__ import annotations

import time
from pathlib import Path
from types import SimpleNamespace

import numpy as np
import torch
from torch import nn

from amot_mj import seeds, threads
from amot_mj.envs.common import EpisodeTally
from amot_mj.io import atomic_write_json
from amot_mj.locks import holds_run
from amot_mj.policies.io import export_sb3_policy
from amot_mj.policies.structured import PairwiseCoordinatorPolicy
from amot_mj.runtime.checkpoints import checkpoint_errors, save_checkpoint, start_run
from amot_mj.runtime.progress import ProgressLog, append_validation
from amot_mj.runtime.stop import stop_requested
from amot_mj.train.advantages import gae


class PerTargetCritic(nn.Module):
    """V_j(S) for every target j: an embedding of column j (where every camera sees target j),
    with the mean embedding over targets as context. Equivariant to permutations of targets.

    Args:
        n: Cameras (a column is 3n wide).
        m: Targets.
        hidden: Width of the embedding and of the head's hidden layer.
    """

    def __init__(self, n: int, m: int, hidden: int = 64):
        super().__init__()
        self.n, self.m = n, m
        self.embed = nn.Sequential(nn.Linear(3 * n, hidden), nn.Tanh(), nn.Linear(hidden, hidden),
                                   nn.Tanh())
        self.head = nn.Sequential(nn.Linear(2 * hidden, hidden), nn.Tanh(), nn.Linear(hidden, 1))

    def forward(self, obs: torch.Tensor) -> torch.Tensor:
        """The per-target values V_j(S).

        Args:
            obs: (B, 3 n m) float32 global states S.

        Returns:
            (B, m) values, one per target.
        """
        b = obs.shape[0]
        column = obs.reshape(b, self.n, self.m, 3).permute(0, 2, 1, 3).reshape(b, self.m, -1)
        h = self.embed(column)
        ctx = h.mean(dim=1, keepdim=True).expand(-1, self.m, -1)
        return self.head(torch.cat([h, ctx], dim=-1)).squeeze(-1)  # (b, m)


def _bit_log_probs(logits: torch.Tensor, g: torch.Tensor) -> torch.Tensor:
    """log Bernoulli(g | sigmoid(logits)), elementwise."""
    return -nn.functional.binary_cross_entropy_with_logits(logits, g, reduction="none")


@holds_run
def train_factored(*, make_env, eval_fn, run_dir: Path, meta: dict, cfg, total_steps: int,
                   n_envs: int, seed: int, hyper: dict, resume: bool = False,
                   progress: bool = True, checkpoint_every: int = 4000, eval_every: int = 4000,
                   stop_after: int | None = None) -> dict:
    """Train (or resume) a pairwise coordinator with per-target advantages.

    Args:
        make_env: Builds one `CoordinatorEnv` copy (no arguments); its ``info`` must hold
            ``target_reward`` (r_j) and ``reward_vdm2c``.
        eval_fn: ``eval_fn(policy_like) -> dict`` with ``score`` (picks ``best/``) and
            ``vdm2c`` (``validation.csv``); ``policy_like`` has SB3's ``policy``, spaces and
            ``predict``.
        run_dir: The run folder (locked while it trains).
        meta: What defines the run (``config`` and the kind of run); a resumed run must match
            it, and its ``config`` goes into the exported policies.
        cfg: The preset's config (cameras, targets, ``coordinator_period``).
        total_steps: Coordinator decisions (each runs ``coordinator_period`` control steps).
        n_envs: Environment copies, stepped one by one in this process.
        seed: The training seed (torch, the bits' sampling, the copies' episodes).
        hyper: Hyperparameters over those of the joint PPO recipe: learning_rate, gamma,
            gae_lambda, n_steps, batch_size, n_epochs, clip_range, ent_coef, max_grad_norm,
            hidden, row_context, range_mask.
        resume: Continue the run from its latest checkpoint.
        progress: Show a progress bar.
        checkpoint_every: Decisions between checkpoints (and one at the end).
        eval_every: Decisions between evaluations (and one at the end).
        stop_after: Stop after that many new decisions (for tests of interruption and resume);
            None: run to ``total_steps``.

    Returns:
        The same summary as `train_sb3`: ``num_timesteps``, ``new_steps``, ``wall_s``,
        ``steps_per_s``, ``env_steps``, ``best_score``.
    """
    seeds.check_train_seed(seed)
    torch.manual_seed(seed)
    threads.for_training()
    h = {"learning_rate": 3e-4, "gamma": 0.95, "gae_lambda": 0.95, "n_steps": 128,
         "batch_size": 128, "n_epochs": 10, "clip_range": 0.2, "ent_coef": 0.0,
         "max_grad_norm": 0.5, "hidden": 64, "row_context": False, "range_mask": None, **hyper}
    run_dir = Path(run_dir)
    ckpt = start_run(run_dir, {**meta, "algo": "ppo-per-target", "hyper": h, "seed": seed,
                               "n_envs": n_envs}, resume, ("policy", "critic", "opt"))
    envs = [make_env() for _ in range(n_envs)]
    n, m = cfg.n_cameras, cfg.n_targets
    obs_space, act_space = envs[0].observation_space, envs[0].action_space
    policy = PairwiseCoordinatorPolicy(obs_space, act_space, lambda _: h["learning_rate"],
                                       n_cameras=n, n_targets=m, hidden=h["hidden"],
                                       row_context=h["row_context"], range_mask=h["range_mask"])
    critic = PerTargetCritic(n, m, h["hidden"])
    actor_params = list(policy.mlp_extractor.actor.parameters())
    opt = torch.optim.Adam(actor_params + list(critic.parameters()), lr=h["learning_rate"])
    steps, wall0, episodes, best = 0, 0.0, 0, -np.inf
    if ckpt is not None:
        with checkpoint_errors(run_dir):
            policy.load_state_dict(ckpt["policy"])
            critic.load_state_dict(ckpt["critic"])
            opt.load_state_dict(ckpt["opt"])
            steps, wall0, episodes = int(ckpt["steps"]), float(ckpt["wall_s"]), int(ckpt["episodes"])
            best = float(ckpt.get("best", -np.inf))
    gen = torch.Generator().manual_seed(seeds.training_seed("coordinator", seed, 0) % 2**63
                                        + steps)
    spc = cfg.coordinator_period
    log = ProgressLog(run_dir, total_steps, steps, wall0, progress, tensorboard=True)
    like = SimpleNamespace(policy=policy, observation_space=obs_space, action_space=act_space,
                           predict=policy.predict)
    extra = {"config": meta.get("config", {}), "credit": "per-target"}

    def next_seed():
        nonlocal episodes
        episodes += 1
        return seeds.training_seed("coordinator", seed, episodes - 1)

    def evaluate():
        nonlocal best
        res = eval_fn(like)
        log.update(steps, {f"eval/{k}": v for k, v in res.items()})
        append_validation(run_dir, steps * spc, res["vdm2c"])  # one row per check
        if res["score"] > best:
            best = res["score"]
            export_sb3_policy(like, run_dir / "best" / "policy",
                              {**extra, "eval": res, "num_timesteps": steps})
            atomic_write_json(run_dir / "best" / "metrics.json", {**res, "num_timesteps": steps})

    def checkpoint():
        log.flush()
        save_checkpoint(run_dir, {"policy": policy.state_dict(), "critic": critic.state_dict(),
                                  "opt": opt.state_dict(), "episodes": episodes, "best": best},
                        steps, log.wall_s())

    obs = np.stack([e.reset(seed=next_seed())[0] for e in envs]).astype(np.float32)
    tally = EpisodeTally(n_envs)
    limit = total_steps if stop_after is None else min(total_steps, steps + stop_after)
    last_eval = last_ckpt = steps
    T, new = h["n_steps"], 0
    t0 = time.perf_counter()
    while steps < limit and not stop_requested():
        buf_o = np.zeros((T, n_envs, obs.shape[1]), np.float32)
        buf_g = np.zeros((T, n_envs, n * m), np.float32)
        buf_lp = np.zeros((T, n_envs, n * m), np.float32)
        buf_r = np.zeros((T, n_envs, m), np.float32)
        buf_v = np.zeros((T + 1, n_envs, m), np.float32)
        buf_d = np.zeros((T, n_envs, 1), np.float32)
        boot = np.zeros((T, n_envs, m), np.float32)
        for t in range(T):
            with torch.no_grad():
                x = torch.as_tensor(obs)
                logits = policy.mlp_extractor.forward_actor(x)
                g = torch.bernoulli(torch.sigmoid(logits), generator=gen)
                buf_lp[t] = _bit_log_probs(logits, g).numpy()
                buf_v[t] = critic(x).numpy()
            buf_o[t], buf_g[t] = obs, g.numpy()
            for e, env in enumerate(envs):
                o, r, _, trunc, info = env.step(buf_g[t, e].astype(np.int8))
                buf_r[t, e] = info["target_reward"]
                ended = tally.add(r, np.array([trunc]), info["reward_vdm2c"], slice(e, e + 1))
                if trunc:
                    buf_d[t, e] = 1.0
                    with torch.no_grad():
                        boot[t, e] = critic(torch.as_tensor(o[None], dtype=torch.float32))[0].numpy()
                    log.episode((steps + (t + 1) * n_envs) * spc, *ended[0])
                    o, _ = env.reset(seed=next_seed())
                obs[e] = o
        with torch.no_grad():
            buf_v[T] = critic(torch.as_tensor(obs)).numpy()
        dones = np.broadcast_to(buf_d, buf_r.shape)
        adv = gae(buf_r, buf_v, dones, boot, h["gamma"], h["gae_lambda"])  # (T, E, m)
        ret = adv + buf_v[:T]
        _update(policy, critic, opt, actor_params, h, n, m, buf_o.reshape(T * n_envs, -1),
                buf_g.reshape(T * n_envs, -1), buf_lp.reshape(T * n_envs, -1),
                adv.reshape(T * n_envs, m), ret.reshape(T * n_envs, m), gen, log, steps)
        steps += T * n_envs
        new += T * n_envs
        log.update(steps)
        if steps - last_eval >= eval_every or steps >= limit:
            last_eval = steps
            evaluate()
        if steps - last_ckpt >= checkpoint_every or steps >= limit:
            last_ckpt = steps
            checkpoint()
    wall = time.perf_counter() - t0
    export_sb3_policy(like, run_dir / "final" / "policy", {**extra, "num_timesteps": steps})
    total_wall = log.wall_s()
    log.close()
    return {"num_timesteps": steps, "new_steps": new, "wall_s": total_wall,
            "steps_per_s": new / wall if wall > 0 else 0.0, "env_steps": steps * spc,
            "best_score": best}


def per_target_surrogate(logits, g, old_lp, adv_bits, clip: float):
    """PPO's clipped surrogate with one ratio and one advantage per assignment bit: bit g_ij's
    ratio pi(g_ij) / pi_old(g_ij) weighs ``adv_bits[:, i m + j]`` (target j's advantage).

    Args:
        logits: (B, n m) the current policy's logits of the bits.
        g: (B, n m) float 0/1, the sampled bits.
        old_lp: (B, n m) the bits' log probabilities when they were sampled.
        adv_bits: (B, n m) advantage of each bit (its target's).
        clip: PPO's clip range epsilon (ratios clipped to [1 - clip, 1 + clip]).

    Returns:
        (loss, ratios): the scalar surrogate loss (to minimise) and the (B, n m) ratios.
    """
    ratio = torch.exp(_bit_log_probs(logits, g) - old_lp)
    clipped = torch.clamp(ratio, 1 - clip, 1 + clip)
    return -torch.min(ratio * adv_bits, clipped * adv_bits).mean(), ratio


def _update(policy, critic, opt, actor_params, h, n, m, o, g, old_lp, adv, ret, gen, log,
            steps) -> None:
    o, g = torch.as_tensor(o), torch.as_tensor(g)
    old_lp, adv, ret = torch.as_tensor(old_lp), torch.as_tensor(adv), torch.as_tensor(ret)
    adv = (adv - adv.mean()) / (adv.std() + 1e-8)
    adv_bits = adv[:, None, :].expand(-1, n, -1).reshape(len(adv), n * m)  # A_j for bit (i, j)
    N, B = len(o), h["batch_size"]
    stats = {}
    for _ in range(h["n_epochs"]):
        perm = torch.randperm(N, generator=gen)
        for s in range(0, N, B):
            i = perm[s:s + B]
            logits = policy.mlp_extractor.forward_actor(o[i])
            pg_loss, ratio = per_target_surrogate(logits, g[i], old_lp[i], adv_bits[i],
                                                  h["clip_range"])
            p = torch.sigmoid(logits)
            entropy = nn.functional.binary_cross_entropy_with_logits(logits, p).mean()
            v_loss = nn.functional.mse_loss(critic(o[i]), ret[i])
            loss = pg_loss - h["ent_coef"] * entropy + 0.5 * v_loss
            opt.zero_grad()
            loss.backward()
            nn.utils.clip_grad_norm_(actor_params + list(critic.parameters()), h["max_grad_norm"])
            opt.step()
            stats = {"train/policy_loss": pg_loss.item(), "train/value_loss": v_loss.item(),
                     "train/clip_fraction": float(((ratio - 1).abs() > h["clip_range"]).float()
                                                  .mean())}
    log.update(steps, stats)
