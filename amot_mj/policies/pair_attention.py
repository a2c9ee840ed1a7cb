"""The pair-attention encoder of the layout-free networks (torch alone, no SB3): one shared MLP
embeds every (camera, target) pair's `amot_mj.encoding.entity_features`, then axial blocks let
every pair attend to the other targets of its camera (its row) and, unless ``columns`` is off,
to the other cameras of its target (its column), each a masked multi-head self-attention with a
residual and a pre-norm, then a shared feed-forward layer. Absent cameras and targets are masked
out of every attention and their embeddings are zero, so the output on the present pairs is the
same at any capacity.

The layout-free coordinator (`amot_mj.policies.entity`) and the MAPPO generalist
(`amot_mj.policies.mappo_entity`: its critic over the whole grid, its actor on one camera's row
with ``columns=False``) are built on it.
"""

from __future__ import annotations

import torch
from torch import nn

__all__ = ["ENTITY_DIM", "PairAttentionEncoder", "pool_present"]

ENTITY_DIM = 7  # len(amot_mj.encoding.ENTITY_FEATURES)


class _AxialBlock(nn.Module):
    """Row attention, column attention (``columns``) and a feed-forward layer, each pre-norm and
    residual."""

    def __init__(self, hidden: int, heads: int, columns: bool = True):
        super().__init__()
        self.row = nn.MultiheadAttention(hidden, heads, batch_first=True)
        self.col = nn.MultiheadAttention(hidden, heads, batch_first=True) if columns else None
        self.norms = nn.ModuleList(nn.LayerNorm(hidden) for _ in range(3 if columns else 2))
        self.ff = nn.Sequential(nn.Linear(hidden, 2 * hidden), nn.Tanh(),
                                nn.Linear(2 * hidden, hidden))

    @staticmethod
    def _attend(att: nn.MultiheadAttention, x: torch.Tensor, absent: torch.Tensor):
        """Self-attention over the middle axis of x (L, S, H), absent (L, S) keys masked; a line
        with no key present attends to all of them (its output is zeroed by the caller)."""
        empty = absent.all(dim=-1, keepdim=True)
        out, _ = att(x, x, x, key_padding_mask=absent & ~empty, need_weights=False)
        return out

    def forward(self, h: torch.Tensor, seen: torch.Tensor) -> torch.Tensor:
        b, n, m, d = h.shape
        x = self.norms[0](h).reshape(b * n, m, d)
        h = h + self._attend(self.row, x, ~seen.reshape(b * n, m)).reshape(b, n, m, d)
        if self.col is not None:
            x = self.norms[1](h).transpose(1, 2).reshape(b * m, n, d)
            a = self._attend(self.col, x, ~seen.transpose(1, 2).reshape(b * m, n))
            h = h + a.reshape(b, m, n, d).transpose(1, 2)
        h = h + self.ff(self.norms[-1](h))
        return h * seen[..., None]


class PairAttentionEncoder(nn.Module):
    """Per-pair embeddings of an (n, m) grid of entity features, for any n and m.

    Args:
        hidden: The embedding width (a multiple of ``heads``).
        blocks: Axial attention blocks (row, then column, then feed-forward).
        heads: Attention heads.
        columns: Whether the blocks attend over the columns too (a target's cameras); False:
            over the rows alone, so that each camera's embeddings depend on its own row only.

    Raises:
        ValueError: ``hidden`` is not a multiple of ``heads``.
    """

    def __init__(self, hidden: int = 64, blocks: int = 2, heads: int = 4, columns: bool = True):
        super().__init__()
        if hidden % heads:
            raise ValueError(f"hidden={hidden} must be a multiple of heads={heads}")
        self.hidden = hidden
        self.embed = nn.Sequential(nn.Linear(ENTITY_DIM, hidden), nn.Tanh(),
                                   nn.Linear(hidden, hidden))
        self.blocks = nn.ModuleList(_AxialBlock(hidden, heads, columns) for _ in range(blocks))

    def forward(self, x: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        """Embed every pair.

        Args:
            x: (B, n, m, 7) entity features; a pair is present where its last feature is 1.

        Returns:
            ``(h, seen)``: (B, n, m, hidden) embeddings (zero for absent pairs) and the (B, n, m)
            bool presence.
        """
        seen = x[..., ENTITY_DIM - 1] > 0.5
        h = self.embed(x) * seen[..., None]
        for block in self.blocks:
            h = block(h, seen)
        return h, seen


def pool_present(h: torch.Tensor, seen: torch.Tensor) -> torch.Tensor:
    """The mean and the max of the present entries' embeddings, over the second-to-last axis.

    Args:
        h: (..., K, H) embeddings (zero where absent).
        seen: (..., K) bool presence.

    Returns:
        (..., 2 H): the mean and the max of the present entries, concatenated; zeros where none
        is present.
    """
    count = seen.sum(-1, keepdim=True)
    mean = h.sum(-2) / count.clamp(min=1)
    top = torch.where(seen[..., None], h, torch.full_like(h, -1e4)).amax(-2)
    return torch.cat([mean, torch.where(count > 0, top, torch.zeros_like(top))], dim=-1)
