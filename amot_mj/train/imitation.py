"""Imitation before RL (a variant beyond the paper): the coordinator first learns, by behaviour
cloning, to output the Oracle's best coverage pattern, then PPO trains it as usual.

The demonstrations are coordinator decisions on training episodes of the run's own seed block
(`amot_mj.seeds`, stream ``coordinator``, indices from ``BC_INDEX`` up, disjoint from the PPO
copies' resets): the frozen executors track the Oracle's assignment while it is recorded. Their
control steps count toward the hierarchy's budget (``bc_decisions * coordinator_period``).
"""

from __future__ import annotations

import numpy as np
import torch

from amot_mj import seeds
from amot_mj.policies.oracle import OracleSolver

BC_INDEX = 2 ** 39  # seed-block offset of the demonstration episodes


def collect_oracle_decisions(cfg, executors, n_decisions: int, seed: int):
    """(obs (N, 3nm) float32, assignment (N, nm) int8) from CoordinatorEnv episodes driven by
    the Oracle's best coverage pattern at every decision."""
    from amot_mj.envs import CoordinatorEnv

    env = CoordinatorEnv(cfg, executors)
    solver = OracleSolver(env.sim)
    obs_buf, act_buf, episode = [], [], 0
    obs, _ = env.reset(seed=seeds.training_seed("coordinator", seed, BC_INDEX + episode))
    while len(obs_buf) < n_decisions:
        solver.solve(env.sim.target_pos.copy())
        g = solver.last_assignment.reshape(-1).astype(np.int8)
        obs_buf.append(obs)
        act_buf.append(g)
        obs, _, _, trunc, _ = env.step(g)
        if trunc:
            episode += 1
            obs, _ = env.reset(seed=seeds.training_seed("coordinator", seed, BC_INDEX + episode))
    return np.stack(obs_buf).astype(np.float32), np.stack(act_buf)


def behaviour_clone(policy, obs: np.ndarray, actions: np.ndarray, epochs: int = 20,
                    batch_size: int = 256, lr: float = 1e-3, seed: int = 0) -> list[float]:
    """Maximise the log-likelihood of ``actions`` under an SB3 ActorCriticPolicy over
    MultiBinary actions; returns the mean loss of each epoch."""
    gen = torch.Generator().manual_seed(seed)
    opt = torch.optim.Adam(policy.parameters(), lr=lr)
    x, y = torch.as_tensor(obs), torch.as_tensor(actions, dtype=torch.float32)
    losses = []
    policy.set_training_mode(True)
    for _ in range(epochs):
        perm = torch.randperm(len(x), generator=gen)
        total = 0.0
        for s in range(0, len(x), batch_size):
            idx = perm[s:s + batch_size]
            dist = policy.get_distribution(x[idx])
            loss = -dist.log_prob(y[idx]).mean()
            opt.zero_grad()
            loss.backward()
            opt.step()
            total += loss.item() * len(idx)
        losses.append(total / len(x))
    policy.set_training_mode(False)
    return losses
