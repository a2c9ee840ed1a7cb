"""The networks a trained MAPPO or MADDPG policy needs to act: no training code, no logging.

`amot_mj.policies.marl` loads shipped policies with these alone; the trainers
(`amot_mj.marl.mappo`, `amot_mj.marl.maddpg`) build on them.
"""

from __future__ import annotations

import numpy as np
import torch
from torch import nn


def mlp(sizes, act=nn.Tanh, out_gain: float = 1.0) -> nn.Sequential:
    """A fully connected network: orthogonal weights (gain sqrt 2, ``out_gain`` for the last
    layer) and zero biases.

    Args:
        sizes: The layer widths, input first and output last (at least two).
        act: The activation module class put between the layers (none after the last).
        out_gain: The orthogonal gain of the last layer (small, e.g. 0.01, for near-uniform
            initial policies).

    Returns:
        The ``nn.Sequential`` of Linear layers and activations.
    """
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
    """The shared MAPPO actor: (local observation 3m, camera one-hot n) -> 9 logits.

    Args:
        n: Cameras (the one-hot's width).
        m: Targets (the local observation is 3m wide).
        hidden: Width of each of the two hidden tanh layers.

    Returns:
        The ``nn.Sequential`` actor, (..., 3m + n) -> (..., 9) logits.
    """
    return mlp([3 * m + n, hidden, hidden, 9], out_gain=0.01)


class BatchedActors(nn.Module):
    """n independent MLP actors evaluated in one einsum per layer: (..., n, d) -> (..., n, 9).

    Args:
        n: Actors (one per camera).
        d: Each actor's input width (3m for a local observation).
        hidden: Width of each of the two hidden tanh layers.
        out: Each actor's output width (9 actions).
    """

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
        """Run every actor on its own input.

        Args:
            x: (..., n, d) observations, actor i's in row i.

        Returns:
            (..., n, out) logits of the n actors.
        """
        for i in range(3):
            x = torch.einsum("...nd,nde->...ne", x, self.w[i]) + self.b[i]
            if i < 2:
                x = torch.tanh(x)
        return x


class MAPPOPolicy:
    """The trained shared actor, acting greedily (argmax) for every camera.

    Args:
        actor: The shared actor (`MAPPOActor`), put in eval mode.
        n: Cameras.
        m: Targets.
    """

    def __init__(self, actor: nn.Module, n: int, m: int):
        self.actor, self.n, self.m = actor.eval(), n, m
        self.ids = torch.eye(n)

    @torch.no_grad()
    def act(self, obs: np.ndarray) -> np.ndarray:
        """Greedy actions of every camera, each with its camera one-hot appended.

        Args:
            obs: (n, 3m) float32 local observations, one row per camera.

        Returns:
            (n,) int64 actions in 0..8.
        """
        x = torch.as_tensor(obs, dtype=torch.float32)
        return self.actor(torch.cat([x, self.ids], dim=-1)).argmax(-1).numpy()


class MADDPGPolicy:
    """The trained per-camera actors, acting greedily (argmax).

    Args:
        actors: The per-camera actors, put in eval mode.
        n: Cameras.
        m: Targets.
    """

    def __init__(self, actors: BatchedActors, n: int, m: int):
        self.actors, self.n, self.m = actors.eval(), n, m

    @torch.no_grad()
    def act(self, obs: np.ndarray) -> np.ndarray:
        """Greedy actions, one actor per camera.

        Args:
            obs: (n, 3m) float32 local observations, one row per camera.

        Returns:
            (n,) int64 actions in 0..8.
        """
        return self.actors(torch.as_tensor(obs, dtype=torch.float32)).argmax(-1).numpy()
