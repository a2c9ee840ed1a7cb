"""Shared pieces of the MARL trainers: run start and finish, validation, exports (checkpoints:
`amot_mj.runtime.checkpoints`; GAE: `amot_mj.train.advantages`, both re-exported here)."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import torch

from amot_mj import seeds, threads
from amot_mj.io import atomic_torch_save, atomic_write_json
from amot_mj.policies.networks import mlp
from amot_mj.runtime.checkpoints import checkpoint_errors, save_checkpoint, start_run
from amot_mj.runtime.progress import ProgressLog, append_validation
from amot_mj.train.advantages import gae

__all__ = ["Progress", "RunningNorm", "Validator", "begin_training", "check_fields",
           "checkpoint_errors", "finish_training", "gae", "log_prob", "mlp", "sample_actions",
           "save_checkpoint", "start_run", "validation_vdm2c"]

Progress = ProgressLog  # the one progress logger (progress.csv, TensorBoard, tqdm)

# what each kind of hyperparameter allows: (test, the range in words)
_RANGES = {"counts": (lambda v: isinstance(v, int) and v >= 1, "an integer >= 1"),
           "open_unit": (lambda v: 0.0 < v < 1.0, "a number in (0, 1)"),
           "unit": (lambda v: 0.0 < v <= 1.0, "a number in (0, 1]"),
           "fractions": (lambda v: 0.0 <= v < 1.0, "a number in [0, 1)"),
           "nonnegative": (lambda v: v >= 0, "a number >= 0"),
           "positive": (lambda v: v > 0, "a number > 0")}


class RunningNorm:
    """Running mean / variance of a scalar stream (value normalisation)."""

    def __init__(self):
        self.mean, self.var, self.count = 0.0, 1.0, 1e-4

    def update(self, x: np.ndarray) -> None:
        """Take a batch of returns into the running mean and variance.

        Args:
            x: The returns (an array of any shape).
        """
        m, v, c = float(x.mean()), float(x.var()), x.size
        delta, tot = m - self.mean, self.count + c
        self.mean += delta * c / tot
        self.var = (self.var * self.count + v * c + delta ** 2 * self.count * c / tot) / tot
        self.count = tot

    @property
    def std(self) -> float:
        """The running standard deviation (plus 1e-8)."""
        return float(np.sqrt(self.var) + 1e-8)

    def state(self) -> dict:
        """The statistics, for a checkpoint.

        Returns:
            ``{"mean", "var", "count"}``, floats.
        """
        return {"mean": self.mean, "var": self.var, "count": self.count}

    def load(self, d: dict) -> None:
        """Restore the statistics that `state` gave.

        Args:
            d: The dict `state` returned.
        """
        self.mean, self.var, self.count = d["mean"], d["var"], d["count"]


def check_fields(hp, **groups) -> None:
    """The hyperparameters ``hp`` (a dataclass) in range: ``groups`` maps a kind of `_RANGES`
    (counts, open_unit, unit, fractions, nonnegative, positive) to field names. ConfigError
    naming the field, its value, the range and the field's default otherwise."""
    import dataclasses
    import math

    from amot_mj.errors import ConfigError

    defaults = {f.name: f.default for f in dataclasses.fields(hp)}
    for kind, names in groups.items():
        test, words = _RANGES[kind]
        for name in names:
            v = getattr(hp, name)
            number = isinstance(v, (int, float)) and not isinstance(v, bool) and math.isfinite(v)
            if not number or not test(v):
                raise ConfigError(f"{type(hp).__name__}.{name} = {v!r} must be {words}; give "
                                  f"such a value (the default is {defaults[name]!r})")


def log_prob(lg: torch.Tensor, act: torch.Tensor) -> torch.Tensor:
    """``Categorical(logits=lg).log_prob(act)``: the same operations without its argument
    checks."""
    return (lg - lg.logsumexp(-1, keepdim=True)).gather(-1, act.unsqueeze(-1)).squeeze(-1)


def sample_actions(agent, obs: torch.Tensor, rng: torch.Generator):
    """Actions (E, n) of ``agent.logits(obs)`` by inverse-CDF sampling from the generator, and
    their log-probabilities."""
    lg = agent.logits(obs)
    u = torch.rand(lg.shape[:-1], generator=rng, device=lg.device)
    act = (torch.softmax(lg, -1).cumsum(-1) < u[..., None]).sum(-1).clamp(max=8)
    return act, log_prob(lg, act)


def validation_vdm2c(cfg, act, episodes: int, observe=None) -> dict:
    """Mean VDM2C of the greedy policy ``act`` ((n, 3m) observations -> (n,) actions) over the
    first ``episodes`` validation seeds: the score that picks every learned method's best
    checkpoint (the coordinator's `amot_mj.train.phases` rollouts score the same seeds).
    ``observe(env)`` gives what ``act`` takes instead (the entity policy's grid); with a
    config's layout distribution each validation episode draws its layout from its seed."""
    from amot_mj.envs import MultiCameraEnv

    env = MultiCameraEnv(cfg.replace(detector="none"))  # VDM2C needs no detector
    per = []
    for s in seeds.VALIDATION.check(seeds.VAL_SEED_START, episodes):
        env.reset(seed=int(s))
        total, steps = 0.0, 0
        while not env.sim.episode_over:
            env.step_array(act(np.array(env.rp).reshape(env.sim.n, -1) if observe is None
                               else observe(env)))
            total += float(env.geometry.metrics["vdm2c"])
            steps += 1
        per.append(total / steps)
    env.close()
    return {"score": float(np.mean(per)), "vdm2c": float(np.mean(per)), "episodes": episodes}


class Validator:
    """Best-checkpoint selection on validation seeds, as for every learned method of a sweep: at
    every multiple of ``every`` environment control steps that a run crosses (and at its end, and
    after imitation), `validation_vdm2c` of the greedy policy; a better score exports
    ``best/policy.{pt,json}`` and ``best/metrics.json``. ``every`` = 0 turns it off. Validation
    episodes never count toward the run's budget; the best score survives a resume."""

    def __init__(self, cfg, run_dir: Path, every: int, episodes: int, act_fn, weights_fn,
                 meta: dict, observe=None):
        self.cfg, self.run_dir, self.every, self.episodes = cfg, Path(run_dir), every, episodes
        self.act_fn, self.weights_fn, self.meta, self.observe = act_fn, weights_fn, meta, observe
        self.best = -np.inf
        f = self.run_dir / "best" / "metrics.json"
        if f.is_file():
            from amot_mj.io import read_json

            self.best = float(read_json(f, "best-model record", ("score",),
                                        "delete the best/ folder; the next evaluation writes it "
                                        "again")["score"])

    def crossed(self, before: int, after: int) -> bool:
        """Whether a run that went from ``before`` to ``after`` control steps crossed a multiple of
        ``every`` (always False when validation is off)."""
        return self.every > 0 and after // self.every > before // self.every

    def __call__(self, steps: int, prog=None) -> dict | None:
        """Validate the current policy at ``steps`` control steps: append a row to
        ``validation.csv``, log ``eval/vdm2c`` to ``prog`` (a progress log, optional) and export
        ``best/`` when the score beats the best so far. Returns the validation result, or None when
        validation is off."""
        if self.every <= 0:
            return None
        with torch.no_grad():
            res = validation_vdm2c(self.cfg, self.act_fn(), self.episodes, self.observe)
        if prog is not None:
            prog.update(steps, {"eval/vdm2c": res["vdm2c"]})
        append_validation(self.run_dir, steps, res["vdm2c"])  # one row per check: chose best/
        if res["score"] > self.best:
            self.best = res["score"]
            write_policy(self.run_dir, "best", self.weights_fn(),
                         {**self.meta, "num_timesteps": steps})
            atomic_write_json(self.run_dir / "best" / "metrics.json",
                              {**res, "num_timesteps": steps})
        return res


def write_policy(run_dir: Path, which: str, weights: dict, meta: dict) -> None:
    """``<which>/policy.pt`` (state dicts) + ``<which>/policy.json``, atomically."""
    atomic_torch_save(weights, Path(run_dir) / which / "policy.pt")
    atomic_write_json(Path(run_dir) / which / "policy.json", meta)


def policy_meta(algo: str, n: int, m: int, hidden: int, cfg, extra: dict | None = None) -> dict:
    """A policy description (``policy.json``): the algorithm, the sizes, the config, and
    ``extra`` (the entity policy's ``policy`` entry: its class and sizes)."""
    return {"format": f"amot_mj.{algo}/1", "algo": algo, "n_cameras": n, "n_targets": m,
            "hidden": hidden, "config": cfg.to_dict(), **(extra or {})}


def begin_training(algo: str, cfg, run_dir: Path, hp, resume: bool, required=(),
                   backend: str = "native", device: str = "cpu", workers: int = 0,
                   batch: bool = True, record: dict | None = None, entities: bool = False):
    """Run folder (or resume check), seeding, one torch thread, the vectorised env copies:
    ``backend="native"`` (`VecMultiCamera`, MultiCameraEnv copies in this process) or
    ``"warp"`` (`amot_mj.envs.warp_vec.BatchedVec`, all copies as MuJoCo Warp worlds on ``device``);
    native with ``workers`` >= 1: the copies in that many processes (`ShardedVecMultiCamera`,
    the same numbers); ``batch`` False steps the in-process copies one by one instead of as a
    batch (one World; the same numbers, slower). ``record``: what ``config.json`` records of
    ``hp`` (None: all its fields); ``entities``: the in-process copies give the entity grid
    (the entity policy; `VecMultiCamera` does with a layout distribution anyway).
    Returns (run_dir, latest checkpoint dict or None, the vectorised env)."""
    from dataclasses import asdict

    from amot_mj.marl.team_envs import VecMultiCamera

    if backend not in ("native", "warp"):
        raise ValueError(f"backend={backend!r} is not 'native' or 'warp'")
    if workers and backend != "native":
        raise ValueError("workers step native copies; the warp backend batches its worlds")
    seeds.check_train_seed(hp.seed)
    run_dir = Path(run_dir)
    meta = {"kind": algo, "config": cfg.to_dict(),
            "hp": {**(asdict(hp) if record is None else record), "total_steps": None}}
    if backend != "native":  # native runs keep the meta they always had (resume compares it)
        meta["backend"] = {"kind": backend, "device": device}
    ckpt = start_run(run_dir, meta, resume, required)
    torch.manual_seed(hp.seed)
    threads.for_training()
    if backend == "warp":
        from amot_mj.envs.warp_vec import BatchedVec

        return run_dir, ckpt, BatchedVec(cfg, hp.n_envs, hp.seed, stream=algo, device=device)
    if workers:
        from amot_mj.marl.team_envs import ShardedVecMultiCamera

        return run_dir, ckpt, ShardedVecMultiCamera(cfg, hp.n_envs, hp.seed, stream=algo,
                                                    workers=workers)
    return run_dir, ckpt, VecMultiCamera(cfg, hp.n_envs, hp.seed, stream=algo, batch=batch,
                                         entities=True if entities else None)


def finish_training(algo: str, cfg, run_dir: Path, hp, prog: ProgressLog, vec, weights: dict,
                    steps: int, new: int, extra: dict | None = None) -> dict:
    """Export ``final/policy.{pt,json}`` (``extra``: more of its description, `policy_meta`),
    close the logs, and summarise the run."""
    write_policy(run_dir, "final", weights,
                 {**policy_meta(algo, vec.n, vec.m, hp.hidden, cfg, extra), "num_timesteps": steps})
    wall = prog.wall_s()
    recent = float(np.mean(prog.recent)) if prog.recent else None  # no episode ended yet
    prog.close()
    if callable(getattr(vec, "close", None)):
        vec.close()  # worker processes, where there are any
    return {"num_timesteps": steps, "env_steps": steps, "new_steps": new, "wall_s": wall,
            "steps_per_s": steps / wall if wall else 0.0, "recent_vdm2c": recent}


def make_validator(algo: str, cfg, run_dir: Path, hp, n: int, m: int, policy_fn, weights_fn,
                   extra: dict | None = None, act_fn=None, observe=None):
    """The run's `Validator` (``hp.eval_every``, ``hp.eval_episodes``), exporting what
    ``weights_fn()`` returns, acting with ``policy_fn()`` (a greedy MAPPO / MADDPG policy), or
    with ``act_fn()`` on what ``observe(env)`` gives (the entity policy); ``extra``: more of
    the exported description (`policy_meta`)."""
    meta = policy_meta(algo, n, m, hp.hidden, cfg, extra)
    return Validator(cfg, run_dir, hp.eval_every, hp.eval_episodes,
                     act_fn or (lambda: policy_fn().act), weights_fn, meta, observe)
