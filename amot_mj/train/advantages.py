"""Advantage estimates shared by the on-policy trainers (MAPPO, the factored coordinator)."""

from __future__ import annotations

import numpy as np
import torch

__all__ = ["gae"]


def gae(rewards, values, dones, boot, gamma: float, lam: float):
    """Generalised advantage estimates for episodes that end only by truncation.

    Where ``dones[t]``, the episode was cut after step t: its next value is ``boot[t]`` (the value
    of the state it was cut at), not ``values[t + 1]`` (the next episode's first state), and the
    recursion does not run across the cut. The arrays are all NumPy arrays or all torch tensors.

    Args:
        rewards: (T, E) rewards of T steps of E environment copies.
        values: (T + 1, E) value estimates; values[T] the value after the last step.
        dones: (T, E), 1 (or True) where the episode was cut after step t.
        boot: (T, E) value of the state each step's episode was cut at (read where ``dones``).
        gamma: Discount per step.
        lam: GAE's lambda.

    Returns:
        (T, E) advantages: float32 for NumPy input, a tensor on the inputs' device for torch.
    """
    if isinstance(rewards, torch.Tensor):  # the device-resident loop: the same recursion
        adv, last = torch.zeros_like(rewards), torch.zeros_like(rewards[0])
        for t in reversed(range(len(rewards))):
            next_v = torch.where(dones[t] > 0, boot[t], values[t + 1])
            last = rewards[t] + gamma * next_v - values[t] + gamma * lam * (1.0 - dones[t]) * last
            adv[t] = last
        return adv
    T = len(rewards)
    adv = np.zeros_like(rewards, dtype=np.float32)
    last = np.zeros(rewards.shape[1:], np.float32)
    for t in reversed(range(T)):
        nonterm = 1.0 - dones[t]
        next_v = np.where(dones[t] > 0, boot[t], values[t + 1])
        delta = rewards[t] + gamma * next_v - values[t]
        last = delta + gamma * lam * nonterm * last
        adv[t] = last
    return adv
