"""Imitation before RL: a policy first learns a teacher's actions by behaviour cloning, then
PPO trains it as usual (a warm start; the cloned policy is a best-model candidate too).

- Coordinator (a variant beyond the paper, ``hrl_bc``): the teacher is the Oracle's best coverage
  pattern; the frozen executors track it while it is recorded. Their control steps count toward
  the hierarchy's budget (``bc_decisions * coordinator_period``).
- Executors (``bc_steps``): the teacher is the scripted centring tracker (`ScriptedExecutor`),
  which centres the targets' mean (``bc_centre="mean"``, the default) or their midrange
  (``"midrange"``).
  With probability ``noise`` the executed action is uniform random while the label stays the
  teacher's (noise injection, as in DART), so the clone sees the states its own errors lead to.
  Every demonstration step counts toward the executor's budget.

Demonstrations are drawn on training episodes of the run's own seed block (`amot_mj.seeds`,
indices from ``BC_INDEX`` up, disjoint from the PPO copies' resets). Besides the actions, the
value head is fitted to the demonstrations' discounted returns, so PPO starts with a critic
that matches the cloned actor instead of one that pushes it away.
"""

from __future__ import annotations

import numpy as np
import torch

from amot_mj import seeds
from amot_mj.policies.oracle import OracleSolver

BC_INDEX = 2 ** 39  # seed-block offset of the demonstration episodes


def collect_oracle_decisions(cfg, executors, n_decisions: int, seed: int, gamma: float = 0.95):
    """(obs (N, 3nm) float32, assignment (N, nm) int8, discounted return (N,)) from
    CoordinatorEnv episodes driven by the Oracle's best coverage pattern at every decision."""
    from amot_mj.envs import CoordinatorEnv

    env = CoordinatorEnv(cfg, executors)
    solver = OracleSolver(env.sim)
    obs_buf, act_buf, rew_buf, end_buf, episode = [], [], [], [], 0
    obs, _ = env.reset(seed=seeds.training_seed("coordinator", seed, BC_INDEX + episode))
    while len(obs_buf) < n_decisions:
        solver.solve(env.sim.target_pos.copy())
        g = solver.last_assignment.reshape(-1).astype(np.int8)
        obs_buf.append(obs)
        act_buf.append(g)
        obs, r, _, trunc, _ = env.step(g)
        rew_buf.append(r)
        end_buf.append(trunc)
        if trunc:
            episode += 1
            obs, _ = env.reset(seed=seeds.training_seed("coordinator", seed, BC_INDEX + episode))
    end_buf[-1] = True
    return (np.stack(obs_buf).astype(np.float32), np.stack(act_buf),
            discounted_returns(np.array(rew_buf), np.array(end_buf), gamma))


def collect_scripted_executor_steps(cfg, k: int, n_steps: int, seed: int, gamma: float,
                                    noise: float = 0.3, centre: str = "mean"):
    """(obs (N, 3k) float32, teacher action (N,) int64, discounted return (N,)) from ExecutorEnv
    episodes where the scripted tracker (centring ``centre``) acts, or with probability
    ``noise`` a random action."""
    from amot_mj.control import ScriptedExecutor
    from amot_mj.envs import ExecutorEnv

    if not 0.0 <= noise < 1.0:
        raise ValueError(f"bc noise={noise!r} must be in [0, 1)")
    env, teacher = ExecutorEnv(cfg, k), ScriptedExecutor(cfg, centre)
    stream = seeds.executor_stream(k)
    rng = np.random.default_rng(seeds.training_seed(stream, seed, BC_INDEX - 1))
    everything = np.ones((1, k), dtype=bool)
    obs_buf, act_buf, rew_buf, end_buf, episode = [], [], [], [], 0
    obs, _ = env.reset(seed=seeds.training_seed(stream, seed, BC_INDEX))
    while len(obs_buf) < n_steps:
        a = int(teacher.act(obs.reshape(1, k, 3), everything)[0])
        obs_buf.append(obs)
        act_buf.append(a)
        if rng.random() < noise:
            a = int(rng.integers(env.action_space.n))
        obs, r, _, trunc, _ = env.step(a)
        rew_buf.append(r)
        end_buf.append(trunc)
        if trunc:
            episode += 1
            obs, _ = env.reset(seed=seeds.training_seed(stream, seed, BC_INDEX + episode))
    end_buf[-1] = True
    return (np.stack(obs_buf).astype(np.float32), np.array(act_buf, dtype=np.int64),
            discounted_returns(np.array(rew_buf), np.array(end_buf), gamma))


def discounted_returns(rewards: np.ndarray, ends: np.ndarray, gamma: float) -> np.ndarray:
    """sum_t' gamma^(t'-t) r_t' within each episode (``ends`` marks each episode's last step);
    float32."""
    out = np.zeros(len(rewards), dtype=np.float64)
    acc = 0.0
    for t in range(len(rewards) - 1, -1, -1):
        acc = rewards[t] + (0.0 if ends[t] else gamma * acc)
        out[t] = acc
    return out.astype(np.float32)


def behaviour_clone(policy, obs: np.ndarray, actions: np.ndarray, returns: np.ndarray | None = None,
                    epochs: int = 20, batch_size: int = 256, lr: float = 1e-3, seed: int = 0,
                    value_coef: float = 0.5) -> dict:
    """Maximise the log-likelihood of ``actions`` under an SB3 ActorCriticPolicy (Discrete or
    MultiBinary actions) and, given ``returns``, fit its value head to them (MSE x
    ``value_coef``). Returns the mean per-epoch losses: ``{"policy": [NLL...], "value": [MSE...]}``
    (``value`` empty without returns)."""
    gen = torch.Generator().manual_seed(seed)
    opt = torch.optim.Adam(policy.parameters(), lr=lr)
    x = torch.as_tensor(obs)
    y = torch.as_tensor(actions, dtype=torch.int64 if actions.ndim == 1 else torch.float32)
    ret = None if returns is None else torch.as_tensor(returns, dtype=torch.float32)
    out = {"policy": [], "value": []}
    policy.set_training_mode(True)
    for _ in range(epochs):
        perm = torch.randperm(len(x), generator=gen)
        nll = mse = 0.0
        for s in range(0, len(x), batch_size):
            idx = perm[s:s + batch_size]
            values, log_prob, _ = policy.evaluate_actions(x[idx], y[idx])
            loss = -log_prob.mean()
            nll += loss.item() * len(idx)
            if ret is not None:
                v_loss = torch.nn.functional.mse_loss(values.flatten(), ret[idx])
                mse += v_loss.item() * len(idx)
                loss = loss + value_coef * v_loss
            opt.zero_grad()
            loss.backward()
            opt.step()
        out["policy"].append(nll / len(x))
        if ret is not None:
            out["value"].append(mse / len(x))
    policy.set_training_mode(False)
    return out
