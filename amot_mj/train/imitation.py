"""Imitation before RL: a policy first learns a teacher's actions by behaviour cloning, then
PPO trains it as usual (a warm start; the cloned policy is a best-model candidate too).

- Coordinator (a variant beyond the paper, ``hrl_bc``): the teacher is the Oracle's best coverage
  pattern; the frozen executors track it while it is recorded. Their control steps count toward
  the hierarchy's budget (``bc_decisions * coordinator_period``).
- MAPPO (``mappo_bc``, a variant of the MAPPO baseline): the teacher is the ``scripted`` policy
  (the best-angle pair rule with the midrange tracker, `amot_mj.policies.diagnostic`); the
  shared actor learns every camera's action from its local observation and the critic is
  warmed up on the team's discounted returns (`amot_mj.marl.mappo.imitate`). With
  probability ``noise`` a camera's executed action is uniform random (label: the teacher's).
  Every demonstration control step counts toward the budget.
- Executors (``bc_steps``): the teacher is the scripted centring tracker (`ScriptedExecutor`),
  which centres the targets' mean (``bc_centre="mean"``, the default) or their midrange
  (``"midrange"``).
  With probability ``noise`` the executed action is uniform random while the label stays the
  teacher's (noise injection, as in DART), so the clone sees the states its own errors lead to.
  Every demonstration step counts toward the executor's budget.

Every cloner stops by the same rule (`amot_mj.train.cloning`): the last 10% of the
demonstrations are held out, cloning stops when their loss stops falling, the best held-out
epoch's weights are kept, and the clone is scored beside its teacher before RL (``bc.json``).

Demonstrations are drawn on training episodes of the run's own seed block (`amot_mj.seeds`,
indices from ``BC_INDEX`` up, disjoint from the PPO copies' resets). Besides the actions, the
value head is fitted to the demonstrations' discounted returns, so PPO starts with a critic
that matches the cloned actor instead of one that pushes it away.
"""

from __future__ import annotations

import numpy as np
import torch

from amot_mj import seeds
from amot_mj.encoding import STAY
from amot_mj.policies.oracle import OracleSolver
from amot_mj.train.cloning import BC_MAX_EPOCHS, BC_PATIENCE

BC_INDEX = 2 ** 39  # seed-block offset of the demonstration episodes


def collect_oracle_decisions(cfg, executors, n_decisions: int, seed: int, gamma: float = 0.95,
                             driver=None, first_episode: int = 0, margins: list | None = None):
    """Demonstrations of CoordinatorEnv episodes labelled with the Oracle's best coverage
    pattern at every decision, and by default driven by it.

    Args:
        cfg: The preset's config.
        executors: The frozen executors (`ExecutorBank`) that track the assignments.
        n_decisions: N, the coordinator decisions to record.
        seed: The run's training seed; episodes come from its ``"coordinator"`` block from
            `BC_INDEX` + ``first_episode`` up.
        gamma: Discount per decision, for the returns.
        driver: ``act(obs) -> assignment (nm,)`` that steps the episodes instead of the Oracle
            (the labels stay the Oracle's: DAgger's on-policy states); None: the Oracle.
        first_episode: The first episode's index within the demonstration block.
        margins: A list that gets each decision's `OracleSolver` ``last_margin`` (how near the
            Oracle's choice is to a tie); None: not recorded.

    Returns:
        (obs (N, 3nm) float32 global states, assignment (N, nm) int8, discounted return (N,)
        float32); the last decision ends an episode for the returns.
    """
    from amot_mj.envs import CoordinatorEnv

    env = CoordinatorEnv(cfg, executors)
    solver = OracleSolver(env.sim)
    obs_buf, act_buf, rew_buf, end_buf, episode = [], [], [], [], first_episode
    obs, _ = env.reset(seed=seeds.training_seed("coordinator", seed, BC_INDEX + episode))
    while len(obs_buf) < n_decisions:
        solver.solve(env.sim.target_pos.copy())
        g = solver.last_assignment.reshape(-1).astype(np.int8)
        if margins is not None:
            margins.append(solver.last_margin)
        obs_buf.append(obs)
        act_buf.append(g)
        obs, r, _, trunc, _ = env.step(g if driver is None else driver(obs))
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
    """Demonstrations of ExecutorEnv episodes where the scripted tracker acts, or with
    probability ``noise`` a random action (labelled with the tracker's).

    Args:
        cfg: The config whose optics and ranges the executor trains with.
        k: The executor's number of targets.
        n_steps: N, the control steps to record.
        seed: The run's training seed; episodes come from its k's block from `BC_INDEX` up.
        gamma: Discount per control step, for the returns.
        noise: Probability in [0, 1) that a step executes a uniform random action.
        centre: What the tracker centres: ``"mean"`` or ``"midrange"`` of its targets.

    Returns:
        (obs (N, 3k) float32, teacher action (N,) int64, discounted return (N,) float32).

    Raises:
        ValueError: ``noise`` outside [0, 1).
    """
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


def collect_scripted_team_steps(cfg, n_steps: int, seed: int, gamma: float, noise: float = 0.3,
                                assignments: list | None = None, entities: list | None = None):
    """Demonstrations of MultiCameraEnv episodes (no detector noise) where the ``scripted``
    policy acts, each camera executing a uniform random action instead with probability
    ``noise``.

    Args:
        cfg: The preset's config (its detector is switched off).
        n_steps: N, the control steps to record.
        seed: The run's training seed; episodes come from its ``"mappo"`` block from
            `BC_INDEX` up.
        gamma: Discount per control step, for the returns.
        noise: Probability in [0, 1) that a camera executes a uniform random action.
        assignments: A list that receives the teacher's (n, m) bool assignment of every
            recorded step (what its tracker followed); None: not recorded.
        entities: A list that receives every recorded step's ``(grid (n, m, 7) float32,
            present (n,) bool)``: the entity features and the cameras present, what the MAPPO
            generalist sees (`MultiCameraEnv.entities`); None: not recorded. With a layout
            distribution the arrays are at the world's capacity, an absent camera's label
            `STAY`.

    Returns:
        (obs (N, n, 3m) float32 local observations, state (N, 3nm) float32, teacher actions
        (N, n) int64, discounted team return (N,) float32).

    Raises:
        ValueError: ``noise`` outside [0, 1).
    """
    from amot_mj.envs import MultiCameraEnv
    from amot_mj.policies.diagnostic import make_scripted

    if not 0.0 <= noise < 1.0:
        raise ValueError(f"bc noise={noise!r} must be in [0, 1)")
    env = MultiCameraEnv(cfg.replace(detector="none"))
    teacher = make_scripted(env)
    rng = np.random.default_rng(seeds.training_seed("mappo", seed, BC_INDEX - 1))
    agents, n = env.possible_agents, env.sim.n
    obs_buf, state_buf, act_buf, rew_buf, end_buf, episode = [], [], [], [], [], 0

    def reset():
        s = seeds.training_seed("mappo", seed, BC_INDEX + episode)
        first = env.reset(seed=s)[0]
        teacher.reset(seed=s)
        return first

    obs = reset()
    while len(obs_buf) < n_steps:
        label = teacher.act(obs)
        if assignments is not None:
            assignments.append(teacher.assignment().copy())
        if entities is not None:
            entities.append((env.entities(), env.sim.cams_present.copy()))
        a = np.array([int(label.get(x, STAY)) for x in agents], dtype=np.int64)
        obs_buf.append(env.rp.reshape(n, -1).copy())
        state_buf.append(env.rp.reshape(-1).copy())
        act_buf.append(a)
        explore = rng.random(n) < noise
        executed = np.where(explore, rng.integers(0, 9, n), a)
        live = set(env.agents)  # every camera on a fixed layout without events
        obs, rew, _, trunc, _ = env.step({x: int(executed[i]) for i, x in enumerate(agents)
                                          if x in live})
        first = next(x for x in agents if x in rew)  # the team reward: every agent's is one
        rew_buf.append(rew[first])
        end_buf.append(trunc[first])
        if trunc[first]:
            episode += 1
            obs = reset()
    end_buf[-1] = True
    env.close()
    return (np.stack(obs_buf).astype(np.float32), np.stack(state_buf).astype(np.float32),
            np.stack(act_buf), discounted_returns(np.array(rew_buf), np.array(end_buf), gamma))


def discounted_returns(rewards: np.ndarray, ends: np.ndarray, gamma: float) -> np.ndarray:
    """sum_t' gamma^(t'-t) r_t' within each episode.

    Args:
        rewards: (N,) rewards in order, episodes one after another.
        ends: (N,) bool, True at each episode's last step.
        gamma: Discount per step.

    Returns:
        (N,) float32 discounted returns.
    """
    out = np.zeros(len(rewards), dtype=np.float64)
    acc = 0.0
    for t in range(len(rewards) - 1, -1, -1):
        acc = rewards[t] + (0.0 if ends[t] else gamma * acc)
        out[t] = acc
    return out.astype(np.float32)


def behaviour_clone(policy, obs: np.ndarray, actions: np.ndarray, returns: np.ndarray | None = None,
                    epochs: int = BC_MAX_EPOCHS, batch_size: int = 256, lr: float = 1e-3,
                    seed: int = 0, value_coef: float = 0.5, patience: int = BC_PATIENCE) -> dict:
    """Maximise the log-likelihood of ``actions`` under an SB3 ActorCriticPolicy (Discrete or
    MultiBinary actions) and, given ``returns``, fit its value head to them (MSE x
    ``value_coef``), with Adam, under the stopping rule of every cloner
    (`amot_mj.train.cloning.clone_until_converged`: the last 10% of the demonstrations held
    out, the best held-out epoch's weights kept); the policy is left in eval mode.

    Args:
        policy: The SB3 ActorCriticPolicy (``model.policy``), trained in place.
        obs: (N, d) float32 observations, in the order they were recorded.
        actions: The teacher's labels: (N,) int for Discrete, (N, nm) 0/1 for MultiBinary.
        returns: (N,) discounted returns for the value head; None: the value head is not
            fitted.
        epochs: The most passes over the training part.
        batch_size: Minibatch size.
        lr: Adam's learning rate.
        seed: Seeds the minibatch shuffling.
        value_coef: Weight of the value MSE in the loss.
        patience: Epochs without a fall of the held-out loss before cloning stops.

    Returns:
        The cloning record (`clone_until_converged`'s, with ``demonstrations``,
        ``train_samples`` and ``heldout_samples``), and the per-epoch training losses as
        ``policy`` (NLL) and ``value`` (MSE; empty without returns).
    """
    from amot_mj.train import cloning

    gen = torch.Generator().manual_seed(seed)
    opt = torch.optim.Adam(policy.parameters(), lr=lr)
    cut = cloning.holdout_split(len(obs))
    x = torch.as_tensor(obs)
    y = torch.as_tensor(actions, dtype=torch.int64 if actions.ndim == 1 else torch.float32)
    ret = None if returns is None else torch.as_tensor(returns, dtype=torch.float32)

    def losses(idx):
        values, log_prob, _ = policy.evaluate_actions(x[idx], y[idx])
        nll = -log_prob.mean()
        mse = None if ret is None else torch.nn.functional.mse_loss(values.flatten(), ret[idx])
        return nll, mse

    def train_epoch():
        policy.set_training_mode(True)
        perm = torch.randperm(cut, generator=gen)
        nll_sum = mse_sum = 0.0
        for s in range(0, cut, batch_size):
            idx = perm[s:s + batch_size]
            nll, mse = losses(idx)
            loss = nll if mse is None else nll + value_coef * mse
            nll_sum += nll.item() * len(idx)
            mse_sum += 0.0 if mse is None else mse.item() * len(idx)
            opt.zero_grad()
            loss.backward()
            opt.step()
        return nll_sum / cut, None if ret is None else mse_sum / cut

    def heldout_loss():
        policy.set_training_mode(False)
        nll, mse = losses(torch.arange(cut, len(x)))
        return nll.item(), None if mse is None else mse.item()

    rec = cloning.clone_until_converged(policy, train_epoch, heldout_loss, epochs, patience)
    policy.set_training_mode(False)
    return {**rec, "demonstrations": len(x), "train_samples": cut,
            "heldout_samples": len(x) - cut, "policy": rec["train_loss"],
            "value": rec["train_value_mse"]}
