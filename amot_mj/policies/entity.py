"""The layout-free coordinator: one set of weights for any number of cameras and targets.

Every (camera, target) pair is an entity with its `amot_mj.encoding.entity_features` (its
relative position, the unit vector from the target to the camera, its presence). One shared
MLP embeds every pair; then each block of `PairAttentionEncoder` lets every pair attend to the
other targets of its camera (its row: what else the camera could look at) and to the other
cameras of its target (its column: who else sees the target, and from which direction, which
is what the triangulation angle depends on), each a masked multi-head self-attention with a
residual and a pre-norm, then a shared feed-forward layer. Absent cameras and targets (a
smaller layout padded to the capacity, a camera that failed) are masked out of every attention
and their embeddings are zero, so the output on the present pairs is the same at any capacity.

The actor gives every pair its assignment logit (absent pairs `MASKED_LOGIT`); the critic pools
the present pairs (their mean and max, or their mean alone) into a value. The whole network is equivariant to permuting
the cameras and to permuting the targets, as HiT-MAC's coordinator is by design.
"""

from __future__ import annotations

import torch
from torch import nn

from amot_mj.policies.pair_attention import ENTITY_DIM, PairAttentionEncoder
from amot_mj.policies.structured import MASKED_LOGIT, DirectLogitsPolicy

__all__ = ["ENTITY_DIM", "POOLINGS", "EntityCoordinatorPolicy", "EntityExtractor",
           "PairAttentionEncoder"]

POOLINGS = ("meanmax", "mean")  # the critic's pooling of the present pairs


class EntityExtractor(nn.Module):
    """SB3 features-to-latent module of the layout-free coordinator: the actor's latent is one
    logit per pair, the critic's the present pairs' pooled embedding.

    Args:
        n_cameras: n of the observation (the env's capacity; the weights do not depend on it).
        n_targets: m of the observation.
        hidden: As `PairAttentionEncoder`.
        blocks: As `PairAttentionEncoder`.
        heads: As `PairAttentionEncoder`.
        pooling: The critic's pooling of the present pairs: ``"meanmax"`` (their mean and their
            max, concatenated) or ``"mean"``.
    """

    def __init__(self, n_cameras: int, n_targets: int, hidden: int = 64, blocks: int = 2,
                 heads: int = 4, pooling: str = "meanmax"):
        super().__init__()
        if pooling not in POOLINGS:
            raise ValueError(f"pooling={pooling!r} is not one of {', '.join(POOLINGS)}")
        self.n, self.m, self.pooling = n_cameras, n_targets, pooling
        self.encoder = PairAttentionEncoder(hidden, blocks, heads)
        self.logit = nn.Linear(hidden, 1)
        nn.init.uniform_(self.logit.weight, -1e-3, 1e-3)
        nn.init.zeros_(self.logit.bias)
        self.latent_dim_pi = n_cameras * n_targets
        self.latent_dim_vf = 2 * hidden if pooling == "meanmax" else hidden

    def _encode(self, obs: torch.Tensor):
        return self.encoder(obs.reshape(obs.shape[0], self.n, self.m, ENTITY_DIM))

    def _actor(self, h, seen) -> torch.Tensor:
        logits = self.logit(h).squeeze(-1)
        return torch.where(seen, logits, torch.full_like(logits, MASKED_LOGIT)).flatten(1)

    def _critic(self, h, seen) -> torch.Tensor:
        count = seen.flatten(1).sum(-1, keepdim=True).clamp(min=1)
        mean = h.flatten(1, 2).sum(1) / count
        if self.pooling == "mean":
            return mean
        top = torch.where(seen[..., None], h, torch.full_like(h, -1e4)).flatten(1, 2).amax(1)
        return torch.cat([mean, torch.where(count > 0, top, torch.zeros_like(top))], dim=-1)

    def forward_actor(self, obs: torch.Tensor) -> torch.Tensor:
        """The assignment bits' logits.

        Args:
            obs: (B, 7 n m) flat entity features.

        Returns:
            (B, n m) logits; absent pairs get `MASKED_LOGIT`.
        """
        return self._actor(*self._encode(obs))

    def forward_critic(self, obs: torch.Tensor) -> torch.Tensor:
        """The critic's latent.

        Args:
            obs: (B, 7 n m) flat entity features.

        Returns:
            (B, 2 hidden): the mean and the max of the present pairs' embeddings (``"mean"``
            pooling: (B, hidden), the mean).
        """
        return self._critic(*self._encode(obs))

    def forward(self, obs: torch.Tensor):
        """Both latents from one encoding, as SB3's mlp extractor returns them.

        Args:
            obs: (B, 7 n m) flat entity features.

        Returns:
            ``(logits (B, n m), critic latent (B, 2 hidden) or (B, hidden))``.
        """
        h, seen = self._encode(obs)
        return self._actor(h, seen), self._critic(h, seen)


class EntityCoordinatorPolicy(DirectLogitsPolicy):
    """ActorCriticPolicy whose logits come straight from `EntityExtractor` (no dense head).

    Args:
        observation_space: ``Box(7 n m)``, `amot_mj.envs.CoordinatorEnv` with
            ``features="entity"``.
        action_space: MultiBinary(n m), the assignment bits.
        lr_schedule: SB3's learning-rate schedule.
        n_cameras: n of the spaces.
        n_targets: m of the spaces.
        hidden: As `PairAttentionEncoder`.
        blocks: As `PairAttentionEncoder`.
        heads: As `PairAttentionEncoder`.
        pooling: As `EntityExtractor`.
        **kwargs: Further ``ActorCriticPolicy`` options; ``ortho_init`` defaults to False and
            ``net_arch`` is dropped (the extractor is the network).
    """

    def __init__(self, observation_space, action_space, lr_schedule, n_cameras: int = 4,
                 n_targets: int = 5, hidden: int = 64, blocks: int = 2, heads: int = 4,
                 pooling: str = "meanmax", **kwargs):
        self.n_cameras, self.n_targets = n_cameras, n_targets
        self.hidden, self.blocks, self.heads, self.pooling = hidden, blocks, heads, pooling
        super().__init__(observation_space, action_space, lr_schedule, **kwargs)

    def _build_mlp_extractor(self) -> None:
        self.mlp_extractor = EntityExtractor(self.n_cameras, self.n_targets, self.hidden,
                                             self.blocks, self.heads, self.pooling)

    def _get_constructor_parameters(self) -> dict:
        data = super()._get_constructor_parameters()
        data.update(n_cameras=self.n_cameras, n_targets=self.n_targets, hidden=self.hidden,
                    blocks=self.blocks, heads=self.heads, pooling=self.pooling)
        return data
