"""Phase 1 (executors, per k) and phase 2 (coordinator over frozen executors)."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from amot_mj import seeds
from amot_mj.config import Config
from amot_mj.envs import CoordinatorEnv, ExecutorEnv
from amot_mj.io import atomic_write_json
from amot_mj.policies.hierarchical import ExecutorBank
from amot_mj.seeds import VAL_SEED_START
from amot_mj.text import plural
from amot_mj.train.sb3 import train_sb3


def _rollout_gym(env, model, seeds) -> dict:
    """Deterministic episodes of an SB3 model on a gymnasium env."""
    rewards, vdm, covered = [], [], []
    for s in seeds:
        obs, _ = env.reset(seed=int(s))
        done, total, steps, v, c = False, 0.0, 0, 0.0, 0.0
        while not done:
            action, _ = model.predict(obs, deterministic=True)
            obs, r, term, trunc, info = env.step(action)
            total += r
            v += info.get("reward_vdm2c", info["vdm2c"])
            c += info.get("n_covered", 0)
            steps += 1
            done = term or trunc
        rewards.append(total / steps)
        vdm.append(v / steps)
        covered.append(c / steps)
    return {"score": float(np.mean(rewards)), "reward_per_step": float(np.mean(rewards)),
            "vdm2c": float(np.mean(vdm)), "targets_covered": float(np.mean(covered))}


def _by_vdm2c(res: dict) -> dict:
    """A coordinator's checkpoints are chosen by validation VDM2C, as every learned method's
    (`amot_mj.marl.common.Validator`); its reward (-0.1 when nothing is covered) is kept too."""
    return {**res, "score": res["vdm2c"]}


def train_executor(cfg: Config, k: int, run_dir: Path, total_steps: int, algo: str = "ppo",
                   n_envs: int = 8, seed: int = 0, hyper: dict | None = None,
                   eval_episodes: int = 5, batch: bool = True, **kw) -> dict:
    """Phase 1 for k targets (`train_sb3` does the run).

    Args:
        cfg: The config whose optics and ranges the executor trains with.
        k: The executor's number of targets.
        run_dir: The run folder (``runs/<run_name>/k<k>``).
        total_steps: Environment control steps (demonstrations included).
        algo: ``"ppo"`` or ``"dqn"``.
        n_envs: Environment copies.
        seed: The training seed.
        hyper: Hyperparameters over the defaults (net_arch [64, 64], n_steps and batch_size
            256): SB3's, and ``bc_steps``, ``bc_epochs`` (the most), ``bc_patience``,
            ``bc_eval_episodes``, ``bc_lr``, ``bc_noise``, ``bc_centre`` for a warm start
            cloning the scripted tracker (PPO only; `clone_sb3`).
        eval_episodes: Validation episodes per best-model evaluation.
        batch: The copies in this process step as one batch (`ExecutorVecEnv`; the same
            numbers as DummyVecEnv, its env steps about 2x faster, the run about 1.5x); False:
            one by one (DummyVecEnv). With ``workers`` >= 1 they step in worker processes
            instead.
        **kw: More `train_sb3` arguments (``resume``, ``progress``, ``workers``,
            ``checkpoint_every``, ...).

    Returns:
        `train_sb3`'s summary.
    """
    from amot_mj.train.sb3_envs import ExecutorVecEnv

    hyper = {"net_arch": [64, 64], "n_steps": 256, "batch_size": 256, **(hyper or {})}
    eval_env = ExecutorEnv(cfg, k)
    val = seeds.VALIDATION.check(VAL_SEED_START, eval_episodes)
    meta = {"kind": "executor", "k": k, "config": cfg.to_dict()}
    bc = int(hyper.get("bc_steps", 0))
    if bc and algo != "ppo":
        raise ValueError(f"bc_steps needs algo='ppo' (an actor-critic policy), not {algo!r}")

    def imitate(model) -> dict:
        """Behaviour cloning of the scripted tracker before PPO (fresh runs only)."""
        from amot_mj.control import ScriptedExecutor
        from amot_mj.train.imitation import collect_scripted_executor_steps

        centre = hyper.get("bc_centre", "mean")
        demos = collect_scripted_executor_steps(
            cfg, k, bc, seed, gamma=float(hyper.get("gamma", 0.95)),
            noise=float(hyper.get("bc_noise", 0.3)), centre=centre)
        tracker, everything = ScriptedExecutor(cfg, centre), np.ones((1, k), dtype=bool)
        teacher = (f"the scripted tracker (centre {centre})", lambda env: (
            lambda obs: int(tracker.act(obs.reshape(1, k, 3), everything)[0])))
        rec = clone_sb3(model, demos, hyper, seed, float(hyper.get("bc_lr", 1e-3)), run_dir,
                        lambda: ExecutorEnv(cfg, k), teacher, metric="reward")
        return {"bc_steps": bc, "bc_env_steps": bc, **rec}

    return train_sb3(make_env=lambda: ExecutorEnv(cfg, k), run_dir=run_dir, meta=meta, algo=algo,
                     total_steps=total_steps, n_envs=n_envs, seed=seed,
                     stream=seeds.executor_stream(k), hyper=hyper,
                     evaluate_fn=lambda model: _rollout_gym(eval_env, model, val),
                     init_fn=imitate if bc else None,
                     batched=ExecutorVecEnv if batch else None, **kw)


def range_mask_threshold(cfg: Config) -> float:
    """Distance feature beyond which a (camera, target) pair is masked: the largest covered
    feature, plus how far a target can walk in one coordinator period."""
    from amot_mj.encoding import max_covered_distance_feature

    walk = cfg.target_speed * cfg.coordinator_period  # metres per control step x steps
    return float(max_covered_distance_feature(cfg) + walk / cfg.max_range)


def train_coordinator(cfg: Config, executors_dir: Path, run_dir: Path, total_steps: int,
                      n_envs: int = 4, seed: int = 0, hyper: dict | None = None,
                      eval_episodes: int = 4, batch: bool = True, **kw) -> dict:
    """Phase 2: the coordinator over frozen executors, by SB3 PPO (`train_sb3`) or, with
    per-target credit, `train_factored`.

    Args:
        cfg: The preset's config.
        executors_dir: The executors: a folder of runs (k1/ k2/ ...) or shipped k*.pt.
        run_dir: The run folder.
        total_steps: Coordinator decisions (each runs ``coordinator_period`` control steps).
        n_envs: Environment copies.
        seed: The training seed.
        hyper: Hyperparameters over the defaults (the pairwise policy, n_steps and batch_size
            128, no entropy bonus): SB3's, and ``policy`` (``"pairwise"`` or ``"mlp"``),
            ``mask_range``, ``credit`` (``"joint"`` or ``"per-target"``), ``bc_decisions``,
            ``bc_epochs`` (the most), ``bc_patience`` and ``bc_eval_episodes`` for a warm start
            cloning the Oracle's assignment (`clone_sb3`).
        eval_episodes: Validation episodes per best-model evaluation (scored by VDM2C).
        batch: The in-process copies' simulations step as one batch (`CoordinatorVecEnv`; the
            same numbers as DummyVecEnv); False: one by one.
        **kw: More `train_sb3` (or `train_factored`) arguments (``resume``, ``progress``,
            ``workers``, ...).

    Returns:
        The trainer's summary.
    """
    from amot_mj.train.sb3_envs import CoordinatorVecEnv

    hyper = {"policy": "pairwise", "net_arch": [128, 128], "n_steps": 128, "batch_size": 128,
             "ent_coef": 0.0, **(hyper or {})}
    features = "entity" if hyper["policy"] == "entity" else "state"
    # the generalist's K is its bank's largest k (up to 10 targets in the training layouts); a
    # specialist's is the config's max_executor_targets
    from amot_mj.seeds import MAX_EXECUTOR_K

    bank = ExecutorBank.load(Path(executors_dir), cfg,
                             k_max=MAX_EXECUTOR_K if features == "entity" else None)
    eval_env = CoordinatorEnv(cfg, bank, features)
    if hyper["policy"] in ("pairwise", "entity"):  # the env's capacity (a layout's largest)
        hyper.update(n_cameras=eval_env.sim.n, n_targets=eval_env.sim.m)
        if hyper.pop("mask_range", False):
            if features == "entity":
                raise ValueError("mask_range is for the pairwise policy (the entity policy "
                                 "sees every pair's distance)")
            hyper["range_mask"] = range_mask_threshold(cfg)
    elif hyper["policy"] != "mlp":
        raise ValueError(f"coordinator policy {hyper['policy']!r} is not 'pairwise', 'entity' "
                         "or 'mlp'")
    val = seeds.VALIDATION.check(VAL_SEED_START, eval_episodes)
    meta = {"kind": "coordinator", "config": cfg.to_dict(),
            "executors": str(Path(executors_dir).resolve())}
    bc = int(hyper.get("bc_decisions", 0))

    def imitate(model) -> dict:
        """Behaviour cloning of the Oracle's assignment before PPO (fresh runs only)."""
        from amot_mj.policies.oracle import OracleSolver
        from amot_mj.train.imitation import collect_oracle_decisions

        def oracle(env):
            solver = OracleSolver(env.sim)

            def act(obs):
                solver.solve(env.sim.target_pos.copy())
                return solver.last_assignment.reshape(-1).astype(np.int8)
            return act

        demos = collect_oracle_decisions(cfg, bank, bc, seed, gamma=float(hyper.get("gamma", 0.95)))
        rec = clone_sb3(model, demos, hyper, seed, float(hyper.get("learning_rate", 3e-4)),
                        run_dir, lambda: CoordinatorEnv(cfg, bank, features),
                        ("the Oracle's assignment (the frozen executors tracking it)", oracle))
        return {"bc_decisions": bc, "bc_env_steps": bc * cfg.coordinator_period, **rec}

    credit = hyper.pop("credit", "joint")
    if credit == "per-target":
        if hyper["policy"] != "pairwise" or bc:
            raise ValueError("credit='per-target' needs the pairwise policy and no imitation")
        from amot_mj.train.factored import train_factored

        if kw.pop("workers", 0):
            raise ValueError("credit='per-target' steps its copies in this process; drop workers")

        keep = ("learning_rate", "gamma", "gae_lambda", "n_steps", "batch_size", "n_epochs",
                "clip_range", "ent_coef", "hidden", "row_context", "range_mask")
        return train_factored(make_env=lambda: CoordinatorEnv(cfg, bank, features),
                              eval_fn=lambda model: _by_vdm2c(_rollout_gym(eval_env, model, val)),
                              run_dir=run_dir, meta=meta, cfg=cfg, total_steps=total_steps,
                              n_envs=n_envs, seed=seed,
                              hyper={k: hyper[k] for k in keep if k in hyper}, **kw)
    if credit != "joint":
        raise ValueError(f"credit={credit!r} is not 'joint' or 'per-target'")
    res = train_sb3(make_env=lambda: CoordinatorEnv(cfg, bank, features), run_dir=run_dir,
                    meta=meta,
                    algo="ppo", total_steps=total_steps, n_envs=n_envs, seed=seed,
                    stream="coordinator", hyper=hyper,
                    evaluate_fn=lambda model: _by_vdm2c(_rollout_gym(eval_env, model, val)),
                    steps_per_call=cfg.coordinator_period, init_fn=imitate if bc else None,
                    batched=CoordinatorVecEnv if batch else None, **kw)
    return res


def clone_sb3(model, demos, hyper: dict, seed: int, lr: float, run_dir: Path, make_env,
              teacher, metric: str = "vdm2c") -> dict:
    """Clone a teacher into an SB3 model under the stopping rule of every cloner
    (`amot_mj.train.imitation.behaviour_clone`), score the clone and the teacher before RL on
    the same validation episodes, and write the record to ``<run_dir>/bc.json``.

    Args:
        model: The fresh SB3 PPO model.
        demos: (observations, teacher actions, discounted returns).
        hyper: The run's hyperparameters: ``bc_epochs`` (the most), ``bc_patience`` and
            ``bc_eval_episodes`` (0: no before-RL report) where given.
        seed: Seeds the minibatch shuffling.
        lr: Adam's learning rate.
        run_dir: The run folder.
        make_env: Builds the env the clone and the teacher are scored on.
        teacher: (what the teacher is, in words; ``act_on(env) -> act(obs) -> action``).
        metric: The score of the report: ``"vdm2c"`` (the coordinator's) or ``"reward"`` (an
            executor's, eq. 3-5: one camera has no VDM2C), as the run's validation scores it.

    Returns:
        For ``init.json`` and the summary: `loss_record`'s first and last losses,
        ``bc_epochs_run``, ``bc_epoch_kept`` and ``bc``, the whole record.
    """
    from amot_mj.train import cloning
    from amot_mj.train.imitation import behaviour_clone

    obs, act, ret = demos
    rec = behaviour_clone(model.policy, obs, act, ret,
                          epochs=int(hyper.get("bc_epochs", cloning.BC_MAX_EPOCHS)), lr=lr,
                          seed=seed, patience=int(hyper.get("bc_patience", cloning.BC_PATIENCE)))
    episodes = int(hyper.get("bc_eval_episodes", cloning.BC_EVAL_EPISODES))
    report = None
    if episodes:
        ep, env = cloning.validation_seeds(episodes), make_env()
        value = cloning.reward_of if metric == "reward" else cloning.vdm2c_of
        clone = cloning.episode_means(env, lambda o: model.predict(o, deterministic=True)[0], ep,
                                      value=value)
        taught = cloning.episode_means(env, teacher[1](env), ep, value=value)
        report = cloning.before_rl(clone, taught, teacher[0], ep, metric)
    record = {**{k: rec[k] for k in cloning.RECORD_FIELDS if k in rec}, "before_rl": report}
    cloning.write_record(run_dir, record)
    return {**loss_record(rec), "bc_epochs_run": rec["epochs_run"],
            "bc_epoch_kept": rec["epoch_kept"], "bc": record}


def loss_record(losses: dict) -> dict:
    """First and last epoch of behaviour cloning's policy NLL and value MSE (for init.json).

    Args:
        losses: The per-epoch training losses, ``policy`` and ``value``.

    Returns:
        ``bc_loss_first``, ``bc_loss_last``, ``bc_value_mse_first``, ``bc_value_mse_last``.
    """
    return {"bc_loss_first": losses["policy"][0], "bc_loss_last": losses["policy"][-1],
            "bc_value_mse_first": losses["value"][0], "bc_value_mse_last": losses["value"][-1]}


def summary_line(kind: str, res: dict) -> str:
    return (f"{kind}: {plural(res['num_timesteps'], 'step')} "
            f"({plural(res['env_steps'], 'env control step')}), "
            f"{res['wall_s']:.0f} s, {res['steps_per_s']:.0f} steps/s, best eval score "
            f"{res['best_score']:.4f}")


def write_summary(run_dir: Path, res: dict) -> None:
    atomic_write_json(Path(run_dir) / "summary.json", res)


__all__ = ["VAL_SEED_START", "train_coordinator", "train_executor"]
