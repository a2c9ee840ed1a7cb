"""One SB3 training loop for both phases: run folder, resume, callbacks, export."""

from __future__ import annotations

import contextlib
import time
from pathlib import Path

import numpy as np
import torch
from stable_baselines3 import DQN, PPO
from stable_baselines3.common.callbacks import BaseCallback

from amot_mj import seeds, threads
from amot_mj.io import atomic_write, atomic_write_json, read_json
from amot_mj.locks import holds_run
from amot_mj.policies.io import export_sb3_policy
from amot_mj.policies.sb3_checkpoints import safe_sb3_load
from amot_mj.runtime.progress import ProgressLog, append_validation
from amot_mj.runtime.run_folders import (
    RunMismatchError,
    check_total,
    commit_checkpoint,
    prepare_run,
    read_latest,
)
from amot_mj.runtime.stop import stop_requested
from amot_mj.runtime.workers import make_vec_env
from amot_mj.train.sb3_policies import ALGOS, policy_class, policy_kwargs
from amot_mj.train.settings import SB3_N_STEPS


def atomic_save_model(model, path: Path) -> None:
    """model.save to a temporary file in the same folder, then rename: never a torn zip.

    Args:
        model: The SB3 model.
        path: The zip to write (replaced whole, or left as it was).
    """
    atomic_write(path, lambda tmp: model.save(str(tmp)))


def _validation_row(run_dir: Path, env_steps: int, res: dict) -> None:
    """One best-checkpoint check in ``validation.csv`` (its VDM2C, else its score)."""
    append_validation(run_dir, env_steps, res.get("vdm2c", res["score"]))


def save_best(export, model, run_dir: Path, res: dict, num_timesteps: int) -> None:
    """Export ``best/policy`` and write ``best/metrics.json`` for an evaluation result.

    Args:
        export: Writes a policy: ``export(model, stem, extra_meta)`` (e.g. `export_sb3_policy`
            with the run's config added).
        model: The model to export.
        run_dir: The run folder; ``best/`` goes under it.
        res: The evaluation result (``score``, and ``vdm2c`` etc.), kept in both files.
        num_timesteps: The model's SB3 timesteps at the evaluation, kept in both files.
    """
    export(model, Path(run_dir) / "best" / "policy", {"eval": res, "num_timesteps": num_timesteps})
    atomic_write_json(Path(run_dir) / "best" / "metrics.json",
                      {**res, "num_timesteps": num_timesteps})


class RunCallback(BaseCallback):
    """Progress (`ProgressLog`), periodic atomic checkpoints and best-model evaluation.

    Args:
        run_dir: The run folder: checkpoints, ``best/``, progress and ``validation.csv`` go
            there; an existing ``best/metrics.json`` sets the score to beat.
        total_steps: The run's SB3 timestep budget, for the progress log.
        checkpoint_every: SB3 timesteps between checkpoints (taken at a rollout's start).
        eval_every: SB3 timesteps between evaluations (and one at the end of training).
        evaluate_fn: ``evaluate_fn(model) -> dict``; the dict holds at least ``score`` (higher
            is better), and ``vdm2c`` where there is one.
        steps_per_call: Environment control steps per SB3 timestep (a coordinator decision's
            ``coordinator_period``), for the CSV.
        progress: Show a progress bar.
        export: ``export(model, stem, extra_meta)``, which writes ``stem.pt`` / ``stem.json``
            for a new best model.
        wall_offset: Seconds already spent before learning (an imitation phase), counted in the
            run's wall time when there is no checkpoint yet to carry it.
        steps_offset: Control steps spent before learning (demonstrations), counted in
            ``validation.csv``'s steps.
    """

    def __init__(self, run_dir: Path, total_steps: int, checkpoint_every: int, eval_every: int,
                 evaluate_fn, steps_per_call: int = 1, progress: bool = True, export=None,
                 wall_offset: float = 0.0, steps_offset: int = 0):
        super().__init__()
        self.run_dir = Path(run_dir)
        self.steps_offset = int(steps_offset)  # control steps before RL (demonstrations)
        self.wall_offset = float(wall_offset)
        self.total, self.ckpt_every, self.eval_every = total_steps, checkpoint_every, eval_every
        self.evaluate_fn, self.spc, self.show = evaluate_fn, steps_per_call, progress
        self.export = export  # (model, stem, extra_meta) -> writes stem.pt / stem.json
        self.best = -np.inf
        best_json = self.run_dir / "best" / "metrics.json"
        if best_json.is_file():
            best = read_json(best_json, "best-model record", ("score",),
                             "delete the best/ folder; the next evaluation writes it again")
            if not isinstance(best["score"], (int, float)):
                raise ValueError(f"best-model record {best_json}: 'score' must be a number")
            self.best = float(best["score"])
        self._last_ckpt = self._last_eval = 0
        self._acc_r = self._acc_v = self._acc_n = None
        self.log = None

    def _on_training_start(self) -> None:
        n = self.training_env.num_envs
        self._acc_r, self._acc_v, self._acc_n = np.zeros(n), np.zeros(n), np.zeros(n)
        self._last_ckpt = self._last_eval = self.num_timesteps
        latest = read_latest(self.run_dir)
        self.log = ProgressLog(self.run_dir, self.total, self.num_timesteps,
                               latest["wall_s"] if latest else self.wall_offset, self.show,
                               tensorboard=False)

    def wall_s(self) -> float:
        """Training wall time, carried over on resume.

        Returns:
            Seconds of training so far, the time before a resume included.
        """
        return self.log.wall_s()

    def _on_step(self) -> bool:
        rewards, infos, dones = self.locals["rewards"], self.locals["infos"], self.locals["dones"]
        self._acc_r += rewards
        self._acc_v += [i.get("reward_vdm2c", i.get("vdm2c", 0.0)) for i in infos]
        self._acc_n += 1
        for e in np.flatnonzero(dones):
            self.log.episode(self.num_timesteps * self.spc, self._acc_r[e],
                             self._acc_v[e] / self._acc_n[e])
            self._acc_r[e] = self._acc_v[e] = self._acc_n[e] = 0
        self.log.update(self.num_timesteps)
        if self.num_timesteps - self._last_eval >= self.eval_every:
            self._evaluate()
        return not stop_requested()  # False ends learn() (`amot_mj.runtime.stop`)

    def _on_rollout_start(self) -> None:
        # here, not in _on_step: a step's callback runs before the update on the rollout it
        # ends, so a checkpoint there would lose that update on resume
        if self.num_timesteps - self._last_ckpt >= self.ckpt_every:
            self.checkpoint()

    def _evaluate(self) -> None:
        self._last_eval = self.num_timesteps
        res = self.evaluate_fn(self.model)
        for k, v in res.items():
            self.logger.record(f"eval/{k}", v)
        _validation_row(self.run_dir, self.num_timesteps * self.spc + self.steps_offset, res)
        if res["score"] > self.best:
            self.best = res["score"]
            save_best(self.export, self.model, self.run_dir, res, self.num_timesteps)

    def checkpoint(self) -> None:
        """Write the model's atomic checkpoint ``latest.zip`` at the current step count."""
        self._last_ckpt = self.num_timesteps
        commit_checkpoint(self.run_dir, "latest.zip", lambda tmp: self.model.save(str(tmp)),
                          self.num_timesteps, self.wall_s())

    def _on_training_end(self) -> None:
        if not stop_requested():  # a stopped run ends on its checkpoint, unevaluated
            self._evaluate()
        self.checkpoint()
        self.log.close()


def make_model(algo: str, vec_env, hyper: dict, seed: int, tb_dir: Path):
    """A new SB3 model on the CPU.

    Args:
        algo: ``"ppo"``, else DQN.
        vec_env: The vectorised environment it trains on.
        hyper: The run's hyperparameters (SB3's argument names: ``learning_rate``, ``gamma``,
            ``n_steps``, ``batch_size``, ...; defaults where absent).
        seed: SB3's seed (torch, the action sampling).
        tb_dir: Where it logs TensorBoard.

    Returns:
        The fresh PPO or DQN model.
    """
    common = dict(seed=seed, device="cpu", verbose=0, tensorboard_log=str(tb_dir),
                  learning_rate=hyper.get("learning_rate", 3e-4), gamma=hyper.get("gamma", 0.95))
    if algo == "ppo":
        return PPO(policy_class(algo, hyper), vec_env, n_steps=hyper.get("n_steps", SB3_N_STEPS),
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
    """The schedules to override when a checkpoint is loaded.

    Args:
        algo: ``"ppo"``, else DQN.
        hyper: The run's hyperparameters (``learning_rate``, ``clip_range``,
            ``exploration_final_eps``; defaults where absent).

    Returns:
        {schedule entry: constant value}, as `safe_sb3_load` takes: the learning rate, and
        PPO's clip range or DQN's final exploration rate.
    """
    lr = hyper.get("learning_rate", 3e-4)
    if algo == "ppo":
        return {"lr_schedule": lr, "clip_range": hyper.get("clip_range", 0.2)}
    return {"lr_schedule": lr, "exploration_schedule": hyper.get("exploration_final_eps", 0.05)}


@contextlib.contextmanager
def unchecked_distributions():
    """torch.distributions without their argument checks, for the duration (then as before).

    SB3 builds a distribution object per forward pass; checking its logits and actions costs
    10-20% of an executor PPO run here and changes no number (same seed: the same weights,
    checked). A diverged run still fails: sampling from NaN probabilities raises in torch.

    Yields:
        None, once, with the checks off.
    """
    before = torch.distributions.Distribution._validate_args
    torch.distributions.Distribution.set_default_validate_args(False)
    try:
        yield
    finally:
        torch.distributions.Distribution.set_default_validate_args(before)


@holds_run
def train_sb3(*, make_env, run_dir: Path, meta: dict, algo: str, total_steps: int, n_envs: int,
              seed: int, stream: str, hyper: dict, evaluate_fn, steps_per_call: int = 1,
              resume: bool = False, progress: bool = True, checkpoint_every: int = 20_000,
              eval_every: int = 20_000, stop_after: int | None = None, init_fn=None,
              workers: int = 0, batched=None) -> dict:
    """Train (or resume) and export ``best/policy.{pt,json}`` and ``final/policy.{pt,json}``.

    ``seed`` seeds SB3 (torch, the action sampling); the environment copies reset from the
    training seed block of (``stream``, ``seed``) (`amot_mj.seeds`), never from validation or
    evaluation seeds. ``stop_after`` stops after that many new steps (for tests of interruption
    and resume). ``init_fn(model) -> dict`` runs once on a fresh model before RL (imitation);
    what it returns is kept in ``init.json`` and the summary. ``workers``: 0 steps the copies in
    this process (`DummyVecEnv`, or ``batched``, a subclass that steps them as one batch, where
    given); k >= 1 in k worker processes (`amot_mj.runtime.workers`), with the same results.

    Args:
        make_env: Builds one environment copy (no arguments).
        run_dir: The run folder (locked while it trains).
        meta: What defines the run (``config`` and the kind of run); a resumed run must match
            it, and its ``config`` goes into the exported policies.
        algo: ``"ppo"`` or ``"dqn"``.
        total_steps: The SB3 timestep budget of the whole run (a resumed one must keep it).
        n_envs: Environment copies.
        seed: SB3's seed, and the training seed of the copies' block.
        stream: The seed stream of the copies' episodes.
        hyper: The run's hyperparameters (`make_model`, `policy_kwargs`).
        evaluate_fn: ``evaluate_fn(model) -> dict`` with at least ``score`` (`RunCallback`).
        steps_per_call: Environment control steps per SB3 timestep.
        resume: Continue the run from its latest checkpoint.
        progress: Show a progress bar.
        checkpoint_every: SB3 timesteps between checkpoints.
        eval_every: SB3 timesteps between evaluations.
        stop_after: Stop after that many new steps (for tests of interruption and resume);
            None: run to ``total_steps``.
        init_fn: ``init_fn(model) -> dict``, run once on a fresh model before RL (imitation);
            what it returns is kept in ``init.json`` and the summary. None: no such phase.
        workers: Worker processes stepping the copies; 0: this process.
        batched: A DummyVecEnv subclass that steps the in-process copies as one batch; None:
            DummyVecEnv.

    Returns:
        The summary: ``num_timesteps``, ``new_steps``, ``wall_s``, ``steps_per_s``,
        ``env_steps`` (control steps, demonstrations included), ``best_score``, and the
        ``init_fn`` record.

    Raises:
        RunExistsError: A fresh run's folder exists already.
        RunMismatchError: A resumed run's checkpoint, record or settings disagree.
    """
    if algo not in ALGOS:
        raise ValueError(f"algo={algo!r} is not one of {sorted(ALGOS)}")
    seeds.check_train_seed(seed)
    # Small MLPs gain nothing from intra-op threads; one thread per run lets runs share cores.
    threads.for_training()
    run_dir = Path(run_dir)
    latest = prepare_run(run_dir, {**meta, "algo": algo, "hyper": hyper, "seed": seed,
                                   "n_envs": n_envs}, resume)
    if latest is not None:
        check_total(run_dir, total_steps)  # before any environment copy starts
    vec = make_vec_env([make_env for _ in range(n_envs)], workers, batched)
    if latest is not None:
        model = safe_sb3_load(ALGOS[algo], latest, vec, schedules_for(algo, hyper),
                              {"policy_kwargs": policy_kwargs(hyper),
                               "policy_class": policy_class(algo, hyper)})
        model.tensorboard_log = str(run_dir / "tb")
        rec = read_latest(run_dir)
        if rec is not None and rec["num_timesteps"] != model.num_timesteps:
            raise RunMismatchError(f"--resume: checkpoint {latest} holds step "
                                   f"{model.num_timesteps}, its record "
                                   f"{run_dir / 'checkpoints' / 'latest.json'} step "
                                   f"{rec['num_timesteps']}; restore both from a copy, or delete "
                                   f"{run_dir} and start the run again")
    else:
        model = make_model(algo, vec, hyper, seed, run_dir / "tb")
    extra = {"config": meta.get("config", {})}

    def export(m, stem, more):
        export_sb3_policy(m, stem, {**extra, **more})

    init = {}
    if init_fn is not None:
        init_file = run_dir / "init.json"
        if latest is None:
            t_init = time.perf_counter()
            init = init_fn(model)
            res = evaluate_fn(model)  # before any RL: the initialised policy is a candidate too
            _validation_row(run_dir, int(init.get("bc_env_steps", 0)), res)
            init["init_eval_score"] = res["score"]
            init["init_wall_s"] = time.perf_counter() - t_init  # counted in the run's wall time
            save_best(export, model, run_dir, res, 0)
            atomic_write_json(init_file, init)
        elif init_file.is_file():
            init = read_json(init_file, "initialisation record")
    done = model.num_timesteps
    # SB3 seeds the copies with ``seed + i`` when it builds the model; reseed them from the
    # run's training block (offset by the steps done, so a resumed run draws new episodes).
    vec.seed(seeds.training_seed(stream, seed, done * n_envs))
    remaining = max(total_steps - done, 0)
    if stop_after is not None:
        remaining = min(remaining, stop_after)
    cb = RunCallback(run_dir, total_steps, checkpoint_every, eval_every, evaluate_fn,
                     steps_per_call, progress, export=export,
                     wall_offset=float(init.get("init_wall_s", 0.0)),
                     steps_offset=int(init.get("bc_env_steps", 0)))
    t0 = time.perf_counter()
    if remaining > 0:
        model._last_obs = None  # reset the copies (with the seeds above) when learning starts
        with unchecked_distributions():
            model.learn(remaining, callback=cb, reset_num_timesteps=False, tb_log_name="run",
                        progress_bar=False)
    wall = time.perf_counter() - t0
    new_steps = model.num_timesteps - done
    export_sb3_policy(model, run_dir / "final" / "policy",
                      {**extra, "num_timesteps": model.num_timesteps})
    vec.close()
    latest_rec = read_latest(run_dir)
    total_wall = latest_rec["wall_s"] if latest_rec else wall + float(init.get("init_wall_s", 0.0))
    return {"num_timesteps": model.num_timesteps, "new_steps": new_steps, "wall_s": total_wall,
            "steps_per_s": new_steps / wall if wall > 0 else 0.0,  # strict JSON: no NaN
            "env_steps": model.num_timesteps * steps_per_call + int(init.get("bc_env_steps", 0)),
            "best_score": cb.best, **init}
