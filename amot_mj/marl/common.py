"""Shared pieces of the MARL trainers: networks, checkpoints, run loop bookkeeping."""

from __future__ import annotations

import csv
import json
import os
import time
from pathlib import Path

import numpy as np
import torch
from torch import nn
from tqdm.auto import tqdm

from amot_mj.train.runs import atomic_write_text, prepare_run


def mlp(sizes, act=nn.Tanh, out_gain: float = 1.0) -> nn.Sequential:
    layers = []
    for i in range(len(sizes) - 1):
        lin = nn.Linear(sizes[i], sizes[i + 1])
        nn.init.orthogonal_(lin.weight, gain=out_gain if i == len(sizes) - 2 else np.sqrt(2))
        nn.init.zeros_(lin.bias)
        layers.append(lin)
        if i < len(sizes) - 2:
            layers.append(act())
    return nn.Sequential(*layers)


def atomic_torch_save(obj, path: Path) -> None:
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_name(f".{path.name}.{os.getpid()}.tmp")
    torch.save(obj, tmp)
    os.replace(tmp, path)


def save_checkpoint(run_dir: Path, state: dict, steps: int, wall_s: float) -> None:
    """``checkpoints/latest.pt`` (all training state) and ``latest.json``, both atomically."""
    atomic_torch_save({**state, "steps": steps, "wall_s": wall_s},
                      Path(run_dir) / "checkpoints" / "latest.pt")
    atomic_write_text(Path(run_dir) / "checkpoints" / "latest.json",
                      json.dumps({"num_timesteps": steps, "wall_s": wall_s}))


def load_weights(path: Path):
    """torch.load with weights_only=True and a clear error for a corrupt file."""
    try:
        return torch.load(path, map_location="cpu", weights_only=True)
    except Exception as err:
        raise ValueError(f"cannot load {path}: {err}; the file is corrupt or not a checkpoint of "
                         "amot_mj - delete it (or restore it) and retry") from err


def start_run(run_dir: Path, meta: dict, resume: bool) -> dict | None:
    """Create (or check, for --resume) the run folder; returns the latest checkpoint or None."""
    latest = prepare_run(run_dir, meta, resume, checkpoint="latest.pt")
    return load_weights(latest) if latest is not None else None


class Progress:
    """progress.csv (env_steps, wall_s, episode_reward, episode_vdm2c), TensorBoard, a tqdm bar."""

    def __init__(self, run_dir: Path, total: int, start: int, wall_offset: float, show: bool):
        from torch.utils.tensorboard import SummaryWriter

        self.run_dir = Path(run_dir)
        self.t0, self.offset = time.perf_counter(), wall_offset
        self.csv_file = open(self.run_dir / "progress.csv", "a", newline="")  # noqa: SIM115
        self.csv = csv.writer(self.csv_file)
        if self.csv_file.tell() == 0:
            self.csv.writerow(["env_steps", "wall_s", "episode_reward", "episode_vdm2c"])
        self.tb = SummaryWriter(str(self.run_dir / "tb"))
        self.bar = tqdm(total=total, initial=start, disable=not show, desc=self.run_dir.name,
                        unit="step", smoothing=0.05)
        self.recent: list[float] = []

    def wall_s(self) -> float:
        return self.offset + time.perf_counter() - self.t0

    def episodes(self, steps: int, finished) -> None:
        for ret, vdm in finished:
            self.csv.writerow([steps, f"{self.wall_s():.2f}", f"{ret:.5f}", f"{vdm:.5f}"])
            self.recent = (self.recent + [vdm])[-20:]
            self.tb.add_scalar("rollout/episode_vdm2c", vdm, steps)
            self.tb.add_scalar("rollout/episode_reward", ret, steps)

    def update(self, steps: int, scalars: dict) -> None:
        for k, v in scalars.items():
            self.tb.add_scalar(k, v, steps)
        self.bar.update(steps - self.bar.n)
        if self.recent:
            self.bar.set_postfix(vdm2c=f"{np.mean(self.recent):.3f}", refresh=False)

    def close(self) -> None:
        self.csv_file.close()
        self.tb.close()
        self.bar.close()


def write_policy(run_dir: Path, which: str, weights: dict, meta: dict) -> None:
    """``<which>/policy.pt`` (state dicts) + ``<which>/policy.json``, atomically."""
    atomic_torch_save(weights, Path(run_dir) / which / "policy.pt")
    atomic_write_text(Path(run_dir) / which / "policy.json", json.dumps(meta, indent=2))


def policy_meta(algo: str, n: int, m: int, hidden: int, cfg) -> dict:
    return {"format": f"amot_mj.{algo}/1", "algo": algo, "n_cameras": n, "n_targets": m,
            "hidden": hidden, "config": cfg.to_dict()}


def begin_training(algo: str, cfg, run_dir: Path, hp, resume: bool):
    """Run folder (or resume check), seeding, one torch thread, the vectorised env copies.
    Returns (run_dir, latest checkpoint dict or None, VecMultiCamera)."""
    from dataclasses import asdict

    from amot_mj.marl.vec import VecMultiCamera

    run_dir = Path(run_dir)
    meta = {"kind": algo, "config": cfg.to_dict(), "hp": {**asdict(hp), "total_steps": None}}
    ckpt = start_run(run_dir, meta, resume)
    torch.manual_seed(hp.seed)
    torch.set_num_threads(1)
    return run_dir, ckpt, VecMultiCamera(cfg, hp.n_envs, hp.seed)


def finish_training(algo: str, cfg, run_dir: Path, hp, prog: Progress, vec, weights: dict,
                    steps: int, new: int) -> dict:
    """Export ``final/policy.{pt,json}``, close the logs, and summarise the run."""
    write_policy(run_dir, "final", weights,
                 {**policy_meta(algo, vec.n, vec.m, hp.hidden, cfg), "num_timesteps": steps})
    wall = prog.wall_s()
    recent = float(np.mean(prog.recent)) if prog.recent else float("nan")
    prog.close()
    return {"num_timesteps": steps, "env_steps": steps, "new_steps": new, "wall_s": wall,
            "steps_per_s": steps / wall if wall else float("nan"), "recent_vdm2c": recent}
