"""The MAPPO generalist (``MAPPOConfig.policy = "entity"``): one set of weights for any number of
cameras and targets, trained over a layout distribution by `amot_mj.marl.mappo.train_mappo`.

The actor is `amot_mj.policies.mappo_entity.EntityMAPPOActor` (each camera on its own row of the
entity grid: decentralised execution); the centralised critic is the coordinator's
`amot_mj.policies.pair_attention.PairAttentionEncoder` over the whole (n, m) grid, its present
pairs' mean and max pooled to one value. Absent cameras are masked out of the PPO loss: the
policy loss and the entropy average over the present cameras alone.
"""

from __future__ import annotations

import dataclasses

import numpy as np
import torch
from torch import nn

from amot_mj.errors import ConfigError
from amot_mj.policies.mappo_entity import POLICY_CLASS, EntityMAPPOActor, entity_actions
from amot_mj.policies.networks import mlp
from amot_mj.policies.pair_attention import PairAttentionEncoder, pool_present

__all__ = ["ENTITY_FIELDS", "EntityMAPPOAgent", "EntityMAPPOCritic", "checkpoint_episodes",
           "policy_record", "resolve_policy", "rollout_entities"]

ENTITY_FIELDS = ("policy", "blocks", "heads", "critic_blocks")  # MAPPOConfig's entity fields


class EntityMAPPOCritic(nn.Module):
    """The centralised critic: the pair-attention encoder over every pair, the present pairs'
    mean and max pooled, a small head to one value.

    Args:
        hidden: The encoder's width (a multiple of ``heads``) and the head's hidden width.
        blocks: Axial attention blocks (rows, then columns); 0: none, so the value pools the
            pairs' own embeddings (a Deep Sets critic, the cheapest).
        heads: Attention heads.
    """

    def __init__(self, hidden: int = 64, blocks: int = 1, heads: int = 4):
        super().__init__()
        self.encoder = PairAttentionEncoder(hidden, blocks, heads)
        self.head = mlp([2 * hidden, hidden, 1], out_gain=1.0)

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        """The value of every grid.

        Args:
            x: (..., n, m, 7) entity features.

        Returns:
            (...,) values, in the units of the normalised returns.
        """
        lead, (n, m) = x.shape[:-3], x.shape[-3:-1]
        h, seen = self.encoder(x.reshape(-1, n, m, x.shape[-1]))
        return self.head(pool_present(h.flatten(1, 2), seen.flatten(1))).reshape(lead)


class EntityMAPPOAgent(nn.Module):
    """The MAPPO generalist's networks, with `amot_mj.marl.mappo.MAPPOAgent`'s interface
    (``logits``, ``value``) on the entity grid. No weight depends on n or m: a state dict loads
    into an agent of any capacity.

    Args:
        n: Cameras of the copies (the capacity of their layouts).
        m: Targets of the copies.
        hidden: The networks' width (a multiple of ``heads``).
        blocks: Attention blocks of the actor, and of the critic unless ``critic_blocks``.
        heads: Attention heads.
        critic_blocks: The critic's attention blocks (0: none); None: ``blocks``.
    """

    def __init__(self, n: int, m: int, hidden: int = 64, blocks: int = 1, heads: int = 4,
                 critic_blocks: int | None = None):
        super().__init__()
        self.n, self.m, self.hidden, self.blocks, self.heads = n, m, hidden, blocks, heads
        self.actor = EntityMAPPOActor(hidden, blocks, heads)
        self.critic = EntityMAPPOCritic(hidden, blocks if critic_blocks is None else critic_blocks,
                                        heads)

    def logits(self, entities: torch.Tensor) -> torch.Tensor:
        """Every camera's logits, each from its own row.

        Args:
            entities: (..., n, m, 7) float32 entity features.

        Returns:
            (..., n, 9) logits.
        """
        return self.actor(entities)

    def value(self, entities: torch.Tensor) -> torch.Tensor:
        """The critic's value of the whole grid.

        Args:
            entities: (..., n, m, 7) float32 entity features.

        Returns:
            (...,) values, in the units of the normalised returns.
        """
        return self.critic(entities)

    def greedy(self):
        """The greedy acting function of the validation: ``act((entities, present))``."""
        actor = self.actor

        def act(x):
            return entity_actions(actor, *x)

        return act


def resolve_policy(cfg, hp):
    """The hyperparameters a run trains with: a layout distribution takes the entity policy
    (``policy="mlp"``, the default, binds the weights to one layout); the entity policy's own
    refusals.

    Args:
        cfg: The run's config.
        hp: The `amot_mj.marl.mappo.MAPPOConfig`.

    Returns:
        ``hp``, or a copy of it with ``policy="entity"``.

    Raises:
        ConfigError: ``blocks``, ``heads`` or ``critic_blocks`` set for the MLP policy on one
            fixed layout.
    """
    if hp.policy == "mlp" and cfg.layout is not None:
        hp = dataclasses.replace(hp, policy=POLICY_CLASS)
    if hp.policy == "mlp":
        defaults = {f.name: f.default for f in dataclasses.fields(hp)}
        for name in ("blocks", "heads", "critic_blocks"):
            if getattr(hp, name) != defaults[name]:
                raise ConfigError(f"MAPPOConfig.{name} = {getattr(hp, name)!r} sets the entity "
                                  "policy's attention; give policy='entity' (or a layout "
                                  f"distribution), or leave {name} at {defaults[name]!r}")
        return hp
    return hp


def policy_record(hp) -> dict:
    """The policy description's ``policy`` entry of an entity run: its class and sizes."""
    return {"policy": {"class": POLICY_CLASS, "hidden": hp.hidden, "blocks": hp.blocks,
                       "heads": hp.heads}}


def checkpoint_episodes(vec) -> int:
    """The episode counter an entity run's checkpoint saves. Where every copy's episode has just
    begun (a rollout that ended on an episode boundary: ``rollout`` a multiple of
    ``episode_steps``), the counter before those episodes, so that the resume's reset draws
    them again and the resumed run goes on exactly as the uninterrupted one; elsewhere the
    counter itself (the resume starts every copy afresh, as the MLP policy's always does).

    Args:
        vec: The copies (`amot_mj.marl.team_envs.VecMultiCamera`).

    Returns:
        The counter to save.
    """
    fresh = all(e.sim.t == 0 for e in vec.envs)  # the copies step together: all or none
    return vec.episodes - vec.n_envs if fresh and vec.episodes >= vec.n_envs else vec.episodes


def rollout_entities(agent, vec, vnorm, rng, T, entities, present, prog, steps):
    """T steps of the copies (`amot_mj.marl.team_envs.VecMultiCamera` with entities) into NumPy
    buffers: what MAPPO's native rollout records, the entity grid as both the
    actor's and the critic's input, and the present cameras (the loss mask).

    Args:
        agent: The `EntityMAPPOAgent`.
        vec: The copies.
        vnorm: The value normalisation (`amot_mj.marl.common.RunningNorm`).
        rng: The torch generator the actions are sampled from.
        T: Steps per copy.
        entities: (E, n, m, 7) the copies' current entity grids.
        present: (E, n) bool, their present cameras.
        prog: The progress log (episodes that end are reported to it).
        steps: The run's control steps before the rollout.

    Returns:
        ``(buffers, entities, present, steps)``: the buffers (``obs`` and ``state`` both the
        grids, ``present``, ``act``, ``logp``, ``rew``, ``done``, ``val``, ``boot``), the
        copies' grids and present cameras after it, and the control steps after it.
    """
    from amot_mj.envs.team_vector import episode_ends
    from amot_mj.marl.common import sample_actions

    E, n, m = vec.n_envs, vec.n, vec.m
    b = {"obs": np.zeros((T, E, n, m, entities.shape[-1]), np.float32),
         "present": np.zeros((T, E, n), bool),
         "act": np.zeros((T, E, n), np.int64), "logp": np.zeros((T, E, n), np.float32),
         "rew": np.zeros((T, E), np.float32), "done": np.zeros((T, E), np.float32),
         "val": np.zeros((T + 1, E), np.float32), "boot": np.zeros((T, E), np.float32)}

    def value(x):
        return agent.value(torch.as_tensor(x)).numpy() * vnorm.std + vnorm.mean

    for t in range(T):
        with torch.no_grad():
            act, logp = sample_actions(agent, torch.as_tensor(entities), rng)
            b["logp"][t] = logp.numpy()
            b["val"][t] = value(entities)
        b["obs"][t], b["present"][t], b["act"][t] = entities, present, act.numpy()
        _, rew, term, trunc, info = vec.step(b["act"][t])
        entities, present, finished = info["entities"], info["present"], info["episodes"]
        done = episode_ends(term, trunc)
        b["rew"][t], b["done"][t] = rew[:, 0], done
        if done.any():
            with torch.no_grad():
                b["boot"][t] = np.where(done, value(info["final_entities"]), 0.0)
        steps += E
        prog.episodes(steps, finished)
    with torch.no_grad():
        b["val"][T] = value(entities)
    b["state"] = b["obs"]  # the critic sees the whole grid
    return b, entities, present, steps
