"""MAPPO + imitation (``mappo_bc``): the shared actor clones the ``scripted`` team policy before
PPO, under the stopping rule of every cloner (`amot_mj.train.cloning`), and the clone is scored
beside its teacher before RL."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import torch

from amot_mj.train import cloning

__all__ = ["imitate", "team_vdm2c"]

TEACHER = "the scripted policy (best-angled pairs, the midrange tracker)"


def team_vdm2c(env, act, episode_seeds, on_reset=None) -> list[float]:
    """Mean VDM2C per step of each episode of a MultiCameraEnv, as the checkpoint validation
    scores it (`amot_mj.marl.common.validation_vdm2c`, on an env without detector).

    Args:
        env: The `MultiCameraEnv`.
        act: ``act(observations) -> {agent: action}``.
        episode_seeds: The episodes' seeds.
        on_reset: ``on_reset(seed)`` after each reset (a teacher's reset); None: none.

    Returns:
        One mean VDM2C per episode.
    """
    out = []
    for s in episode_seeds:
        obs = env.reset(seed=int(s))[0]
        if on_reset is not None:
            on_reset(int(s))
        total, steps = 0.0, 0
        while not env.sim.episode_over:
            obs = env.step(act(obs))[0]
            total += float(env.geometry.metrics["vdm2c"])
            steps += 1
        out.append(total / steps)
    return out


def _before_rl(cfg, agent, episodes: int, entity: bool = False) -> dict:
    """The clone (the greedy shared actor) and the scripted policy on the same validation
    episodes of one env without detector (with a layout distribution, each episode's layout
    drawn by its seed, the same for both)."""
    from amot_mj.envs import MultiCameraEnv
    from amot_mj.policies.diagnostic import make_scripted
    from amot_mj.policies.networks import MAPPOPolicy

    ep = cloning.validation_seeds(episodes)
    env = MultiCameraEnv(cfg.replace(detector="none"))
    teacher = make_scripted(env)

    if entity:
        from amot_mj.policies.mappo_entity import entity_actions

        def clone_act(obs):
            a = entity_actions(agent.actor, env.entities(), env.sim.cams_present)
            return {x: int(a[i]) for i, x in enumerate(env.possible_agents) if x in obs}
    else:
        clone = MAPPOPolicy(agent.actor, agent.n, agent.m)

        def clone_act(obs):
            a = clone.act(np.array(env.rp).reshape(env.sim.n, -1))
            return {x: int(a[i]) for i, x in enumerate(env.possible_agents)}

    scores = team_vdm2c(env, clone_act, ep)
    taught = team_vdm2c(env, teacher.act, ep, on_reset=lambda s: teacher.reset(seed=s))
    env.close()
    agent.train()
    return cloning.before_rl(scores, taught, TEACHER, ep, "vdm2c")


def imitate(cfg, agent, vnorm, hp, run_dir: Path) -> dict:
    """Behaviour cloning of the ``scripted`` policy before PPO: the shared actor learns the
    teacher's actions on ``hp.bc_steps`` demonstration control steps, and the critic is warmed
    up on the demonstrations' discounted team returns (the value normalisation starts from their
    statistics), as the hierarchy's imitation variant fits its value head. The last 10% of the
    demonstrations are held out, cloning stops when their loss stops falling (at most
    ``hp.bc_epochs`` epochs, ``hp.bc_patience``) and the best held-out epoch's weights are kept;
    the clone and the teacher are then scored on ``hp.bc_eval_episodes`` validation episodes.
    With the entity policy (the MAPPO generalist) the demonstrations are the entity grids of a
    layout distribution, and the absent cameras are left out of the cloning loss.

    Args:
        cfg: The preset's config.
        agent: The `MAPPOAgent` (or `amot_mj.marl.mappo_entity.EntityMAPPOAgent`), trained in
            place.
        vnorm: Its value normalisation (`RunningNorm`), updated with the training part's returns.
        hp: The `MAPPOConfig`.
        run_dir: The run folder, where ``bc.json`` is written.

    Returns:
        For ``init.json`` and the summary: ``bc_steps``, ``bc_env_steps``, ``teacher``, the
        first and last epoch's losses, ``bc_epochs_run``, ``bc_epoch_kept`` and ``bc`` (the
        record `amot_mj.train.cloning.write_record` writes).
    """
    from amot_mj.train.imitation import collect_scripted_team_steps

    entity = getattr(hp, "policy", "mlp") == "entity"
    grids: list | None = [] if entity else None
    obs, state, act, ret = collect_scripted_team_steps(cfg, hp.bc_steps, hp.seed, hp.gamma,
                                                       hp.bc_noise, entities=grids)
    cut = cloning.holdout_split(len(obs))
    vnorm.update(ret[:cut])
    target = (ret - vnorm.mean) / vnorm.std
    gen = torch.Generator().manual_seed(hp.seed)
    opt = torch.optim.Adam(agent.parameters(), lr=hp.bc_lr)
    if entity:  # the actor and the critic both read the entity grid
        x = s = torch.as_tensor(np.stack([g for g, _ in grids]))
        live = torch.as_tensor(np.stack([p for _, p in grids]), dtype=torch.float32)
    else:
        x, s, live = torch.as_tensor(obs), torch.as_tensor(state), None
    y, v = torch.as_tensor(act), torch.as_tensor(target, dtype=torch.float32)

    def losses(idx):
        lg = agent.logits(x[idx])
        ll = (lg - lg.logsumexp(-1, keepdim=True)).gather(-1, y[idx].unsqueeze(-1)).squeeze(-1)
        if entity:  # the present cameras' labels only
            w = live[idx]
            nll = -(ll * w).sum() / w.sum().clamp(min=1.0)
        else:
            nll = -ll.mean()
        return nll, ((agent.value(s[idx]) - v[idx]) ** 2).mean()

    def train_epoch():
        perm = torch.randperm(cut, generator=gen)
        nll_sum = mse_sum = 0.0
        for i in range(0, cut, 256):
            idx = perm[i:i + 256]
            nll, mse = losses(idx)
            loss = nll + 0.5 * mse
            opt.zero_grad()
            loss.backward()
            opt.step()
            nll_sum += nll.item() * len(idx)
            mse_sum += mse.item() * len(idx)
        return nll_sum / cut, mse_sum / cut

    def heldout_loss():
        nll, mse = losses(torch.arange(cut, len(x)))
        return nll.item(), mse.item()

    rec = cloning.clone_until_converged(agent, train_epoch, heldout_loss, hp.bc_epochs,
                                        hp.bc_patience)
    rec.update(demonstrations=len(x), train_samples=cut, heldout_samples=len(x) - cut,
               before_rl=_before_rl(cfg, agent, hp.bc_eval_episodes, entity)
               if hp.bc_eval_episodes else None)
    cloning.write_record(run_dir, rec)
    return {"bc_steps": hp.bc_steps, "bc_env_steps": hp.bc_steps, "teacher": "scripted",
            "bc_loss_first": rec["train_loss"][0], "bc_loss_last": rec["train_loss"][-1],
            "bc_value_mse_first": rec["train_value_mse"][0],
            "bc_value_mse_last": rec["train_value_mse"][-1], "bc_epochs_run": rec["epochs_run"],
            "bc_epoch_kept": rec["epoch_kept"], "bc": rec}
