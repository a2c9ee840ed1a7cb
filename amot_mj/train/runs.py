"""Run folders shared by every training script.

``runs/<run_name>/``::

    config.json          resolved environment config + training arguments (written once)
    tb/                  TensorBoard logs
    progress.csv         env_steps, wall_s, episode reward and VDM2C (for the Fig. 5 plot)
    checkpoints/latest.zip, latest.json   the newest checkpoint (atomic), resumable
    best/policy.pt, best/policy.json, best/metrics.json   the best policy by periodic evaluation
    final/policy.pt, final/policy.json    the policy at the end of training
"""

from __future__ import annotations

import csv
import json
import os
import time
from pathlib import Path

import numpy as np
from stable_baselines3.common.callbacks import BaseCallback
from tqdm.auto import tqdm


class RunMismatchError(ValueError):
    """A resumed run or a loaded checkpoint disagrees with what was asked for."""


def atomic_write_text(path: Path, text: str) -> None:
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_name(f".{path.name}.{os.getpid()}.tmp")
    tmp.write_text(text)
    os.replace(tmp, path)


def atomic_save_model(model, path: Path) -> None:
    """model.save to a temporary file in the same folder, then rename: never a torn zip."""
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_name(f".{path.stem}.{os.getpid()}.tmp.zip")
    model.save(str(tmp))
    os.replace(tmp, path)


def prepare_run(run_dir: Path, meta: dict, resume: bool,
                checkpoint: str = "latest.zip") -> Path | None:
    """Create the run folder or check it for resuming. Returns the checkpoint to resume or None.

    ``meta`` is what defines the run (config and training arguments except step budgets); a
    resumed run must match it, and a fresh run refuses to overwrite an existing one.
    """
    run_dir = Path(run_dir)
    cfg_file = run_dir / "config.json"
    latest = run_dir / "checkpoints" / checkpoint
    if resume:
        if not cfg_file.is_file():
            raise FileNotFoundError(f"--resume: {run_dir} has no config.json; start it without --resume")
        saved = json.loads(cfg_file.read_text())
        diff = {k: (saved.get(k), meta.get(k)) for k in set(saved) | set(meta)
                if k not in ("total_steps",) and saved.get(k) != meta.get(k)}
        if diff:
            raise RunMismatchError(f"--resume: {run_dir} was started with other settings "
                                   f"(saved, asked): {diff}; resume with the same arguments")
        return latest if latest.is_file() else None
    if cfg_file.exists():
        raise FileExistsError(f"run folder {run_dir} exists; pass --resume to continue it or pick "
                              "another --run-name")
    atomic_write_text(cfg_file, json.dumps(meta, indent=2, sort_keys=True))
    return None


class RunCallback(BaseCallback):
    """Progress bar, progress.csv, periodic atomic checkpoints and best-model evaluation.

    ``evaluate_fn(model) -> dict`` must return at least ``score`` (higher is better).
    ``steps_per_call`` converts SB3 timesteps to environment control steps for the CSV.
    """

    def __init__(self, run_dir: Path, total_steps: int, checkpoint_every: int, eval_every: int,
                 evaluate_fn, steps_per_call: int = 1, progress: bool = True, export=None):
        super().__init__()
        self.run_dir = Path(run_dir)
        self.total, self.ckpt_every, self.eval_every = total_steps, checkpoint_every, eval_every
        self.evaluate_fn, self.spc, self.show = evaluate_fn, steps_per_call, progress
        self.export = export  # (model, stem, extra_meta) -> writes stem.pt / stem.json
        self.best = -np.inf
        best_json = self.run_dir / "best" / "metrics.json"
        if best_json.is_file():
            self.best = json.loads(best_json.read_text())["score"]
        self._last_ckpt = self._last_eval = 0
        self._ep_rewards: list[float] = []
        self._ep_vdm2c: list[float] = []
        self._acc_r = self._acc_v = self._acc_n = None

    def _on_training_start(self) -> None:
        n = self.training_env.num_envs
        self._acc_r, self._acc_v, self._acc_n = np.zeros(n), np.zeros(n), np.zeros(n)
        self._last_ckpt = self._last_eval = self.num_timesteps
        self._t0 = time.perf_counter()
        self._t_offset = 0.0
        latest_json = self.run_dir / "checkpoints" / "latest.json"
        if latest_json.is_file():
            self._t_offset = json.loads(latest_json.read_text()).get("wall_s", 0.0)
        self.bar = tqdm(total=self.total, initial=self.num_timesteps, disable=not self.show,
                        desc=self.run_dir.name, unit="step", smoothing=0.05)
        self._csv = open(self.run_dir / "progress.csv", "a", newline="")  # noqa: SIM115
        self._writer = csv.writer(self._csv)
        if self._csv.tell() == 0:
            self._writer.writerow(["env_steps", "wall_s", "episode_reward", "episode_vdm2c"])

    def wall_s(self) -> float:
        return self._t_offset + time.perf_counter() - self._t0

    def _on_step(self) -> bool:
        rewards, infos, dones = self.locals["rewards"], self.locals["infos"], self.locals["dones"]
        self._acc_r += rewards
        self._acc_v += [i.get("reward_vdm2c", i.get("vdm2c", 0.0)) for i in infos]
        self._acc_n += 1
        for e in np.flatnonzero(dones):
            self._ep_rewards.append(self._acc_r[e])
            self._ep_vdm2c.append(self._acc_v[e] / self._acc_n[e])
            self._writer.writerow([self.num_timesteps * self.spc, f"{self.wall_s():.2f}",
                                   f"{self._acc_r[e]:.5f}", f"{self._ep_vdm2c[-1]:.5f}"])
            self._acc_r[e] = self._acc_v[e] = self._acc_n[e] = 0
        self.bar.update(self.num_timesteps - self.bar.n)
        if self._ep_rewards:
            self.bar.set_postfix(ep_rew=f"{np.mean(self._ep_rewards[-20:]):.2f}",
                                 vdm2c=f"{np.mean(self._ep_vdm2c[-20:]):.3f}", refresh=False)
        if self.num_timesteps - self._last_eval >= self.eval_every:
            self._evaluate()
        if self.num_timesteps - self._last_ckpt >= self.ckpt_every:
            self.checkpoint()
        return True

    def _evaluate(self) -> None:
        self._last_eval = self.num_timesteps
        res = self.evaluate_fn(self.model)
        self.logger.record("eval/score", res["score"])
        for k, v in res.items():
            self.logger.record(f"eval/{k}", v)
        if res["score"] > self.best:
            self.best = res["score"]
            self.export(self.model, self.run_dir / "best" / "policy",
                        {"eval": res, "num_timesteps": self.num_timesteps})
            atomic_write_text(self.run_dir / "best" / "metrics.json",
                              json.dumps({**res, "num_timesteps": self.num_timesteps}, indent=2))

    def checkpoint(self) -> None:
        self._last_ckpt = self.num_timesteps
        self._csv.flush()
        atomic_save_model(self.model, self.run_dir / "checkpoints" / "latest.zip")
        atomic_write_text(self.run_dir / "checkpoints" / "latest.json", json.dumps(
            {"num_timesteps": self.num_timesteps, "wall_s": self.wall_s()}))

    def _on_training_end(self) -> None:
        self._evaluate()
        self.checkpoint()
        self.bar.close()
        self._csv.close()
