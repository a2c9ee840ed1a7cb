"""A structured coordinator policy for SB3 PPO over MultiBinary(n m).

Every assignment bit g_ij gets its own logit from one small MLP shared by all (camera, target)
pairs, fed with the pair's own relative position rp_ij, a one-hot of camera i, and the column
rp_{:, j} (where every camera sees target j, which is what the triangulation angle depends on).
The policy is therefore equivariant to permutations of the targets and has far fewer weights
than a flat MLP over S. The critic mean-pools a per-target embedding.

``range_mask`` (a distance feature, or None): pairs whose distance feature rp_ij[2] exceeds it
get the logit ``MASKED_LOGIT``, so g_ij = 0 with probability 1 - 2e-9: a target beyond a
camera's range is never assigned to it (it cannot be covered, and it would pull the camera's
executor away from targets it can cover). The threshold is the largest covered distance feature
plus a margin for the targets' motion over one coordinator period.
"""

from __future__ import annotations

import torch
from stable_baselines3.common.policies import ActorCriticPolicy
from torch import nn

MASKED_LOGIT = -20.0


class PairwiseExtractor(nn.Module):
    """SB3 features-to-latent module of the pairwise coordinator (see the module doc): the actor's
    latent is one logit per (camera, target) pair, the critic's a mean-pooled per-target embedding
    of width ``hidden``.

    Args:
        n_cameras: n, the cameras.
        n_targets: m, the targets.
        hidden: Width of the shared pair MLP's two hidden layers and of the critic's embedding.
        row_context: Also feed each pair the row rp_{i, :} (where camera i sees every target:
            what fits in its view), 3m more inputs.
        range_mask: A distance feature: pairs whose rp_ij[2] exceeds it get `MASKED_LOGIT`
            (never assigned); None: no mask.
    """
    def __init__(self, n_cameras: int, n_targets: int, hidden: int = 64, row_context: bool = False,
                 range_mask: float | None = None):
        super().__init__()
        self.n, self.m, self.hidden, self.row_context = n_cameras, n_targets, hidden, row_context
        self.range_mask = range_mask
        pair_in = 3 + n_cameras + 3 * n_cameras + (3 * n_targets if row_context else 0)
        self.actor = nn.Sequential(nn.Linear(pair_in, hidden), nn.Tanh(), nn.Linear(hidden, hidden),
                                   nn.Tanh(), nn.Linear(hidden, 1))
        nn.init.uniform_(self.actor[-1].weight, -1e-3, 1e-3)
        nn.init.zeros_(self.actor[-1].bias)
        self.critic = nn.Sequential(nn.Linear(3 * n_cameras, hidden), nn.Tanh(),
                                    nn.Linear(hidden, hidden), nn.Tanh())
        self.latent_dim_pi = n_cameras * n_targets
        self.latent_dim_vf = hidden
        self.register_buffer("eye", torch.eye(n_cameras))

    def _pairs(self, obs: torch.Tensor):
        b = obs.shape[0]
        rp = obs.reshape(b, self.n, self.m, 3)
        column = rp.permute(0, 2, 1, 3).reshape(b, 1, self.m, 3 * self.n).expand(-1, self.n, -1, -1)
        onehot = self.eye.reshape(1, self.n, 1, self.n).expand(b, -1, self.m, -1)
        parts = [rp, onehot, column]
        if self.row_context:  # where camera i sees every target (what fits in its view)
            parts.append(rp.reshape(b, self.n, 1, 3 * self.m).expand(-1, -1, self.m, -1))
        return torch.cat(parts, dim=-1), column[:, 0]

    def forward_actor(self, obs: torch.Tensor) -> torch.Tensor:
        """The actor's latent: the assignment bits' logits.

        Args:
            obs: (B, 3 n m) float32 global states S (encoded relative positions, camera-major).

        Returns:
            (B, n m) logits, one per assignment bit g_ij; pairs beyond ``range_mask`` get
            `MASKED_LOGIT`.
        """
        pairs, _ = self._pairs(obs)
        logits = self.actor(pairs).reshape(obs.shape[0], self.n * self.m)
        if self.range_mask is not None:
            far = obs.reshape(obs.shape[0], self.n * self.m, 3)[..., 2] > self.range_mask
            logits = torch.where(far, torch.full_like(logits, MASKED_LOGIT), logits)
        return logits

    def forward_critic(self, obs: torch.Tensor) -> torch.Tensor:
        """The critic's latent: the mean over targets of each target's column embedding.

        Args:
            obs: (B, 3 n m) float32 global states S.

        Returns:
            (B, hidden) latent.
        """
        _, column = self._pairs(obs)
        return self.critic(column).mean(dim=1)

    def forward(self, obs: torch.Tensor):
        """Both latents, as SB3's mlp extractor returns them.

        Args:
            obs: (B, 3 n m) float32 global states S.

        Returns:
            ``(forward_actor(obs), forward_critic(obs))``: (B, n m) logits and (B, hidden)
            critic latent.
        """
        return self.forward_actor(obs), self.forward_critic(obs)


class DirectLogitsPolicy(ActorCriticPolicy):
    """An ActorCriticPolicy whose extractor's actor latent is the action logits themselves (no
    dense head): the base of the structured coordinators. A subclass builds its extractor in
    ``_build_mlp_extractor``.

    Args:
        observation_space: The coordinator's observation space.
        action_space: MultiBinary(n m), the assignment bits.
        lr_schedule: SB3's learning-rate schedule.
        **kwargs: Further ``ActorCriticPolicy`` options; ``ortho_init`` defaults to False and
            ``net_arch`` is dropped (the extractor is the network).
    """

    def __init__(self, observation_space, action_space, lr_schedule, **kwargs):
        kwargs.setdefault("ortho_init", False)
        kwargs.pop("net_arch", None)
        super().__init__(observation_space, action_space, lr_schedule, **kwargs)

    def _build(self, lr_schedule) -> None:
        super()._build(lr_schedule)
        self.action_net = nn.Identity()
        self.optimizer = self.optimizer_class(self.parameters(), lr=lr_schedule(1),
                                              **self.optimizer_kwargs)


class PairwiseCoordinatorPolicy(DirectLogitsPolicy):
    """ActorCriticPolicy whose logits come straight from `PairwiseExtractor` (no dense head).

    Args:
        observation_space: The coordinator's observation space, (3 n m,) global states S.
        action_space: MultiBinary(n m), the assignment bits.
        lr_schedule: SB3's learning-rate schedule (remaining progress in [0, 1] -> rate).
        n_cameras: n, the cameras.
        n_targets: m, the targets.
        hidden: As `PairwiseExtractor`.
        row_context: As `PairwiseExtractor`.
        range_mask: As `PairwiseExtractor`; None: no mask.
        **kwargs: Further ``ActorCriticPolicy`` options; ``ortho_init`` defaults to False and
            ``net_arch`` is dropped (the extractor is the network).
    """

    def __init__(self, observation_space, action_space, lr_schedule, n_cameras: int = 4,
                 n_targets: int = 5, hidden: int = 64, row_context: bool = False,
                 range_mask: float | None = None, **kwargs):
        self.n_cameras, self.n_targets, self.hidden = n_cameras, n_targets, hidden
        self.row_context, self.range_mask = row_context, range_mask
        super().__init__(observation_space, action_space, lr_schedule, **kwargs)

    def _build_mlp_extractor(self) -> None:
        self.mlp_extractor = PairwiseExtractor(self.n_cameras, self.n_targets, self.hidden,
                                               self.row_context, self.range_mask)

    def _get_constructor_parameters(self) -> dict:
        data = super()._get_constructor_parameters()
        data.update(n_cameras=self.n_cameras, n_targets=self.n_targets, hidden=self.hidden,
                    row_context=self.row_context, range_mask=self.range_mask)
        return data
