"""The networks a trained MAPPO or MADDPG policy needs to act: no training code, no logging.

`amot_mj.policies.marl` loads shipped policies with these alone; the trainers
(`amot_mj.marl.mappo`, `amot_mj.marl.maddpg`) build on them.
"""

from __future__ import annotations

import numpy as np
import torch
from torch import nn


def mlp(sizes, act=nn.Tanh, out_gain: float = 1.0) -> nn.Sequential:
    """A fully connected network of layer widths ``sizes`` with ``act`` between the layers:
    orthogonal weights (gain sqrt 2, ``out_gain`` for the last layer) and zero biases."""
    layers = []
    for i in range(len(sizes) - 1):
        lin = nn.Linear(sizes[i], sizes[i + 1])
        nn.init.orthogonal_(lin.weight, gain=out_gain if i == len(sizes) - 2 else np.sqrt(2))
        nn.init.zeros_(lin.bias)
        layers.append(lin)
        if i < len(sizes) - 2:
            layers.append(act())
    return nn.Sequential(*layers)


def MAPPOActor(n: int, m: int, hidden: int = 64) -> nn.Sequential:
    """The shared MAPPO actor: (local observation 3m, camera one-hot n) -> 9 logits."""
    return mlp([3 * m + n, hidden, hidden, 9], out_gain=0.01)


class BatchedActors(nn.Module):
    """n independent MLP actors evaluated in one einsum per layer: (..., n, d) -> (..., n, 9)."""

    def __init__(self, n: int, d: int, hidden: int = 64, out: int = 9):
        super().__init__()
        sizes = [d, hidden, hidden, out]
        self.w = nn.ParameterList()
        self.b = nn.ParameterList()
        for i in range(3):
            w = torch.empty(n, sizes[i], sizes[i + 1])
            for k in range(n):
                nn.init.orthogonal_(w[k], gain=0.01 if i == 2 else np.sqrt(2))
            self.w.append(nn.Parameter(w))
            self.b.append(nn.Parameter(torch.zeros(n, sizes[i + 1])))

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        """Logits (..., n, 9) of the n actors for observations x (..., n, d)."""
        for i in range(3):
            x = torch.einsum("...nd,nde->...ne", x, self.w[i]) + self.b[i]
            if i < 2:
                x = torch.tanh(x)
        return x


class MAPPOPolicy:
    """The trained shared actor, acting greedily (argmax) for every camera."""

    def __init__(self, actor: nn.Module, n: int, m: int):
        self.actor, self.n, self.m = actor.eval(), n, m
        self.ids = torch.eye(n)

    @torch.no_grad()
    def act(self, obs: np.ndarray) -> np.ndarray:
        """Actions (n,) in 0..8 for the local observations obs (n, 3m)."""
        x = torch.as_tensor(obs, dtype=torch.float32)
        return self.actor(torch.cat([x, self.ids], dim=-1)).argmax(-1).numpy()


class MADDPGPolicy:
    """The trained per-camera actors, acting greedily (argmax)."""

    def __init__(self, actors: BatchedActors, n: int, m: int):
        self.actors, self.n, self.m = actors.eval(), n, m

    @torch.no_grad()
    def act(self, obs: np.ndarray) -> np.ndarray:
        """Actions (n,) in 0..8 for the local observations obs (n, 3m), one actor per camera."""
        return self.actors(torch.as_tensor(obs, dtype=torch.float32)).argmax(-1).numpy()
