"""One SB3 training loop for both phases: run folder, resume, callbacks, export."""

from __future__ import annotations

import json
import os
import time
from pathlib import Path

import torch
from stable_baselines3 import DQN, PPO
from stable_baselines3.common.vec_env import DummyVecEnv

from amot_mj.policies.io import export_sb3_policy, safe_sb3_load
from amot_mj.train.runs import RunCallback, prepare_run

ALGOS = {"ppo": PPO, "dqn": DQN}


def policy_kwargs(hyper: dict) -> dict:
    act = {"tanh": torch.nn.Tanh, "relu": torch.nn.ReLU}[hyper.get("activation", "tanh")]
    if hyper.get("policy") == "pairwise":
        return dict(activation_fn=act, n_cameras=hyper["n_cameras"], n_targets=hyper["n_targets"],
                    hidden=hyper.get("hidden", 64), row_context=hyper.get("row_context", False))
    return dict(net_arch=list(hyper.get("net_arch", [64, 64])), activation_fn=act)


def policy_class(algo: str, hyper: dict):
    if hyper.get("policy") == "pairwise":
        from amot_mj.policies.structured import PairwiseCoordinatorPolicy

        return PairwiseCoordinatorPolicy
    return ALGOS[algo].policy_aliases["MlpPolicy"]


def make_model(algo: str, vec_env, hyper: dict, seed: int, tb_dir: Path):
    common = dict(seed=seed, device="cpu", verbose=0, tensorboard_log=str(tb_dir),
                  learning_rate=hyper.get("learning_rate", 3e-4), gamma=hyper.get("gamma", 0.95))
    if algo == "ppo":
        return PPO(policy_class(algo, hyper), vec_env, n_steps=hyper.get("n_steps", 256),
                   batch_size=hyper.get("batch_size", 256), n_epochs=hyper.get("n_epochs", 10),
                   ent_coef=hyper.get("ent_coef", 0.0), clip_range=hyper.get("clip_range", 0.2),
                   gae_lambda=hyper.get("gae_lambda", 0.95),
                   policy_kwargs=policy_kwargs(hyper), **common)
    return DQN("MlpPolicy", vec_env, buffer_size=hyper.get("buffer_size", 100_000),
               learning_starts=hyper.get("learning_starts", 1000),
               batch_size=hyper.get("batch_size", 128), train_freq=hyper.get("train_freq", 4),
               target_update_interval=hyper.get("target_update_interval", 1000),
               exploration_fraction=hyper.get("exploration_fraction", 0.2),
               exploration_final_eps=hyper.get("exploration_final_eps", 0.05),
               policy_kwargs=policy_kwargs(hyper), **common)


def schedules_for(algo: str, hyper: dict) -> dict:
    lr = hyper.get("learning_rate", 3e-4)
    if algo == "ppo":
        return {"lr_schedule": lr, "clip_range": hyper.get("clip_range", 0.2)}
    return {"lr_schedule": lr, "exploration_schedule": hyper.get("exploration_final_eps", 0.05)}


def train_sb3(*, make_env, run_dir: Path, meta: dict, algo: str, total_steps: int, n_envs: int,
              seed: int, hyper: dict, evaluate_fn, steps_per_call: int = 1, resume: bool = False,
              progress: bool = True, checkpoint_every: int = 20_000, eval_every: int = 20_000,
              stop_after: int | None = None) -> dict:
    """Train (or resume) and export ``best/policy.{pt,json}`` and ``final/policy.{pt,json}``.

    ``stop_after`` stops after that many new steps (for tests of interruption and resume).
    Returns a summary with num_timesteps, wall_s and steps_per_s.
    """
    if algo not in ALGOS:
        raise ValueError(f"algo={algo!r} is not one of {sorted(ALGOS)}")
    # Small MLPs gain nothing from intra-op threads; one thread per run lets runs share cores.
    torch.set_num_threads(int(os.environ.get("AMOT_MJ_TORCH_THREADS", "1")))
    run_dir = Path(run_dir)
    latest = prepare_run(run_dir, {**meta, "algo": algo, "hyper": hyper, "seed": seed,
                                   "n_envs": n_envs}, resume)
    vec = DummyVecEnv([lambda i=i: make_env(seed + 1000 * i) for i in range(n_envs)])
    vec.seed(seed)
    if latest is not None:
        model = safe_sb3_load(ALGOS[algo], latest, vec, schedules_for(algo, hyper),
                              {"policy_kwargs": policy_kwargs(hyper),
                               "policy_class": policy_class(algo, hyper)})
        model.tensorboard_log = str(run_dir / "tb")
    else:
        model = make_model(algo, vec, hyper, seed, run_dir / "tb")
    done = model.num_timesteps
    remaining = max(total_steps - done, 0)
    if stop_after is not None:
        remaining = min(remaining, stop_after)
    extra = {"config": meta.get("config", {})}
    cb = RunCallback(run_dir, total_steps, checkpoint_every, eval_every, evaluate_fn,
                     steps_per_call, progress, export=lambda m, stem, more: export_sb3_policy(
                         m, stem, {**extra, **more}))
    t0 = time.perf_counter()
    if remaining > 0:
        model.learn(remaining, callback=cb, reset_num_timesteps=False, tb_log_name="run",
                    progress_bar=False)
    wall = time.perf_counter() - t0
    new_steps = model.num_timesteps - done
    export_sb3_policy(model, run_dir / "final" / "policy",
                      {**extra, "num_timesteps": model.num_timesteps})
    vec.close()
    total_wall = json.loads((run_dir / "checkpoints" / "latest.json").read_text())["wall_s"] \
        if (run_dir / "checkpoints" / "latest.json").is_file() else wall
    return {"num_timesteps": model.num_timesteps, "new_steps": new_steps, "wall_s": total_wall,
            "steps_per_s": new_steps / wall if wall > 0 else float("nan"),
            "env_steps": model.num_timesteps * steps_per_call, "best_score": cb.best}
