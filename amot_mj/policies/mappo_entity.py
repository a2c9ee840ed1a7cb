"""The MAPPO generalist's actor and policy: one set of weights for any number of cameras and
targets.

Each camera acts on its own row of the entity grid (`amot_mj.encoding.entity_features` of its
pairs with every target): the pair-attention encoder with row attention alone
(`amot_mj.policies.pair_attention.PairAttentionEncoder` with ``columns=False``) lets each of its
pairs attend to its other targets, masked to the present ones; the mean and the max of the
present pairs' embeddings feed a small head that gives the camera's 9 action logits. No
information crosses from one camera's row to another's, so execution is decentralised, as the
paper's MAPPO is; the centralised critic that trains it is in `amot_mj.marl.mappo_entity`. No
weight depends on n or m, so the policy trained over a layout distribution acts on any layout.
"""

from __future__ import annotations

import numpy as np
import torch
from torch import nn

from amot_mj.encoding import N_ACTIONS, STAY
from amot_mj.policies.base import Policy
from amot_mj.policies.networks import mlp
from amot_mj.policies.pair_attention import PairAttentionEncoder, pool_present

__all__ = ["POLICY_CLASS", "EntityMAPPOActor", "EntityMAPPOPolicy", "entity_actions"]

POLICY_CLASS = "entity"  # the policy description's ``policy.class`` of the generalist


class EntityMAPPOActor(nn.Module):
    """The decentralised actor: each camera's 9 logits from its own row of the entity grid.

    Args:
        hidden: The encoder's width (a multiple of ``heads``) and the head's hidden width.
        blocks: Row-attention blocks.
        heads: Attention heads.
    """

    def __init__(self, hidden: int = 64, blocks: int = 1, heads: int = 4):
        super().__init__()
        self.hidden, self.blocks, self.heads = hidden, blocks, heads
        self.encoder = PairAttentionEncoder(hidden, blocks, heads, columns=False)
        self.head = mlp([2 * hidden, hidden, N_ACTIONS], out_gain=0.01)

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        """Every camera's logits.

        Args:
            x: (..., n, m, 7) entity features, camera i's pairs in row i.

        Returns:
            (..., n, 9) logits; a camera with no present pair (an absent one) gets the head's
            output for an all-zero pooling, which the caller masks.
        """
        lead, (n, m) = x.shape[:-3], x.shape[-3:-1]
        h, seen = self.encoder(x.reshape(-1, n, m, x.shape[-1]))
        return self.head(pool_present(h, seen)).reshape(*lead, n, N_ACTIONS)


@torch.no_grad()
def entity_actions(actor: EntityMAPPOActor, entities: np.ndarray,
                   present: np.ndarray) -> np.ndarray:
    """Greedy (argmax) actions of the present cameras; absent ones hold still.

    Args:
        actor: The trained actor (in eval mode).
        entities: (n, m, 7) float32 entity features of the step.
        present: (n,) bool, the cameras present.

    Returns:
        (n,) int64 actions in 0..8 (`STAY` for an absent camera).
    """
    a = actor(torch.as_tensor(entities, dtype=torch.float32)).argmax(-1).numpy()
    return np.where(present, a, STAY)


class EntityMAPPOPolicy(Policy):
    """The MAPPO generalist on a `MultiCameraEnv` of any layout: the trained actor's greedy
    action for every present camera, each from its own row of the env's entity grid
    (`MultiCameraEnv.entities`).

    Args:
        env: The `MultiCameraEnv` it acts on (any capacity; a layout distribution included).
        actor: The trained `EntityMAPPOActor` (put in eval mode).
        name: The method's name (``"mappo"`` or ``"mappo_bc"``).
        source: What it acts with (`amot_mj.policies.source.learned`), for the reports.
    """

    def __init__(self, env, actor: EntityMAPPOActor, name: str = "mappo", source=None):
        super().__init__(env)
        self.name, self.actor = name, actor.eval()
        self.n, self.m = env.sim.n, env.sim.m
        if source is not None:
            self.source = source

    def __repr__(self) -> str:
        layout = (f"n{self.n}m{self.m}" if self.env.cfg.layout is None
                  else f"layouts up to n{self.n}m{self.m}")
        return (f"EntityMAPPOPolicy(generalist actor on {layout}, "
                f"{self.source.get('file', 'weights in memory')})")

    def act_array(self, observations: dict) -> np.ndarray:
        """Greedy actions from the env's entity features (which ``observations`` come from).

        Args:
            observations: The live agents' observations (unused: the env's simulation is read).

        Returns:
            (n,) int actions in 0..8, one per camera in agent order (absent ones: `STAY`).
        """
        return entity_actions(self.actor, self.env.entities(), self.env.sim.cams_present)
