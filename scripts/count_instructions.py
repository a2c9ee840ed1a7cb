#!/usr/bin/env python
"""Count the user-space instructions of the single environments' steps and of the trainers'
learning, for this checkout and another commit: a measure that the load of a shared machine does
not move (wall time on these VMs varies up to 1.7x from run to run).

    python scripts/count_instructions.py --against d49d7d9 --json > results/instructions.json

Each workload runs in a fresh process under ``perf stat -e instructions:u`` at two lengths; the
difference over the difference in steps is the instructions per step, without the start-up
(imports, model compilation, the first reset). The workloads (n6m6 for the envs, n4m5 and the
configurations of ``amot-mj bench --train`` for the trainers):

- ``multi``, ``executor``, ``coordinator``: a MultiCameraEnv, ExecutorEnv(k=2) and CoordinatorEnv
  step (the coordinator's per control step) with fixed random actions, resetting when an episode
  ends; ``floor_*``: their floors (`amot_mj.bench.floors`: ``mj_step`` and the sensing core on
  the states the env visits), as ``scripts/bench_commits.py`` times them;
- ``train_executor``, ``train_coordinator``, ``train_mappo``: instructions per control step of
  executor PPO (8 copies as one batch), coordinator PPO (8 copies) and MAPPO.

Needs Linux ``perf`` with access to the user-space counters.
"""

from __future__ import annotations

import argparse
import json
import os
import shutil
import subprocess
import sys
import tempfile
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
ENVS = ("multi", "executor", "coordinator")
FLOORS = tuple(f"floor_{e}" for e in ENVS)  # their floors: mj_step and the sensing core
TRAINERS = ("train_executor", "train_coordinator", "train_mappo")
LENGTHS = {"env": (1000, 31000), "train": (0.125, 1.0)}
STEPPED = ENVS + FLOORS  # workloads counted in env steps  # steps, or the bench's train scale


def workload(name: str, length: float) -> None:
    """Run workload ``name`` for ``length`` (env steps, or the trainer's run scale)."""
    import numpy as np
    import torch

    from amot_mj.config import load_config

    torch.set_num_threads(1)
    rng = np.random.default_rng(0)
    if name in FLOORS:
        from amot_mj.bench import subjects
        from amot_mj.bench.floors import floor_fn, visited_frames

        cfg, env_name = load_config("n6m6"), name.removeprefix("floor_")
        make = {"multi": subjects.bench_multi, "executor": subjects.bench_executor,
                "coordinator": subjects.bench_coordinator}[env_name]
        per = cfg.coordinator_period if env_name == "coordinator" else 1
        env, run = make(cfg, 500, 1)
        frames = visited_frames(env, run, 500 // per)
        executor = (subjects.scripted_executor_arithmetic(env) if env_name == "coordinator"
                    else None)
        floor_fn(env.sim, frames, per, env_name == "multi" and cfg.detector == "projection",
                 executor)(int(length) // per)
        return
    if name in ENVS:
        from amot_mj.envs.coordinator import CoordinatorEnv
        from amot_mj.envs.executor import ExecutorEnv
        from amot_mj.envs.multi_camera import MultiCameraEnv

        cfg, n = load_config("n6m6"), int(length)
        env = {"multi": lambda: MultiCameraEnv(cfg), "executor": lambda: ExecutorEnv(cfg, 2),
               "coordinator": lambda: CoordinatorEnv(cfg)}[name]()
        env.reset(seed=0)
        if name == "coordinator":
            n //= cfg.coordinator_period
        for i in range(n):
            if name == "multi":
                act = {a: int(x) for a, x in zip(env.possible_agents, rng.integers(0, 9, 6),
                                                 strict=True)}
                over = any(env.step(act)[3].values())
            elif name == "executor":
                over = env.step(int(rng.integers(0, 9)))[3]
            else:
                over = env.step(rng.integers(0, 2, env.action_space.shape))[3]
            if over:
                env.reset(seed=i + 1)
        return
    from amot_mj.assets import assets_dir
    from amot_mj.marl import mappo
    from amot_mj.train.phases import train_coordinator, train_executor

    cfg = load_config("n4m5")
    quiet = dict(progress=False, eval_episodes=1, eval_every=10**9, checkpoint_every=10**9)
    run = Path(tempfile.mkdtemp()) / "run"
    try:
        if name == "train_executor":
            train_executor(cfg, 2, run, int(16384 * length), n_envs=8, batch=True, **quiet)
        elif name == "train_coordinator":
            train_coordinator(cfg, assets_dir() / "policies" / "executors", run,
                              int(2048 * length), n_envs=8, batch=True,
                              hyper={"row_context": True, "batch_size": 256}, **quiet)
        else:
            mappo.train_mappo(cfg, run, mappo.MAPPOConfig(total_steps=int(16000 * length)),
                              progress=False, batch=True)
    finally:
        shutil.rmtree(run.parent, ignore_errors=True)


def steps_of(name: str, length: float) -> float:
    """Control steps a workload of ``length`` runs (env steps; the trainers' control steps)."""
    if name in STEPPED:
        return length
    if name == "train_coordinator":  # decisions of coordinator_period control steps each
        from amot_mj.config import load_config

        return int(2048 * length) * load_config("n4m5").coordinator_period
    return int({"train_executor": 16384, "train_mappo": 16000}[name] * length)


def count(tree: Path, name: str, length: float) -> int:
    """User-space instructions of one fresh process running the workload in ``tree``."""
    # a fixed hash seed: string hashing otherwise moves the counts by a few thousand a step
    env = {**os.environ, "PYTHONPATH": str(tree), "PYTHONHASHSEED": "0",
           "MUJOCO_GL": os.environ.get("MUJOCO_GL", "egl")}
    cmd = ["perf", "stat", "-x,", "-e", "instructions:u", sys.executable,
           str(Path(__file__).resolve()), "--workload", name, str(length)]
    res = subprocess.run(cmd, env=env, cwd=tree, capture_output=True, text=True, check=False)
    if res.returncode:
        raise SystemExit(f"error: {name} in {tree} failed:\n{res.stderr[-2000:]}")
    for line in res.stderr.splitlines():
        if "instructions" in line and line.split(",")[0].isdigit():
            return int(line.split(",")[0])
    raise SystemExit(f"error: perf printed no instruction count:\n{res.stderr[-2000:]}")


def per_step(tree: Path, name: str) -> float:
    """Instructions per control step of workload ``name`` in ``tree``, start-up subtracted."""
    short, long = LENGTHS["env" if name in STEPPED else "train"]
    return (count(tree, name, long) - count(tree, name, short)) / (
        steps_of(name, long) - steps_of(name, short))


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    p.add_argument("--against", help="also count this commit (a git revision)")
    p.add_argument("--only", nargs="+", choices=STEPPED + TRAINERS,
                   default=list(STEPPED + TRAINERS))
    p.add_argument("--json", action="store_true")
    p.add_argument("--workload", nargs=2, help=argparse.SUPPRESS)
    a = p.parse_args(argv)
    if a.workload:
        workload(a.workload[0], float(a.workload[1]))
        return 0
    if shutil.which("perf") is None:
        raise SystemExit("error: Linux perf is needed (apt-get install linux-perf)")
    trees = {"this": ROOT}
    with tempfile.TemporaryDirectory() as tmp:
        if a.against:
            trees[a.against] = Path(tmp) / "against"
            subprocess.run(["git", "-C", str(ROOT), "worktree", "add", "--detach",
                            str(trees[a.against]), a.against], check=True, capture_output=True)
        try:
            out = {name: {k: per_step(t, name) for k, t in trees.items()} for name in a.only}
        finally:
            if a.against:
                subprocess.run(["git", "-C", str(ROOT), "worktree", "remove", "--force",
                                str(trees[a.against])], check=False, capture_output=True)
    if a.against:
        for r in out.values():
            r["this_over_against"] = r["this"] / r[a.against]
    if a.json:
        print(json.dumps({"against": a.against, "instructions_per_step": out}, indent=2))
        return 0
    for name, r in out.items():
        extra = (f"  {a.against}: {r[a.against]:12,.0f}  this / that: {r['this_over_against']:.3f}"
                 if a.against else "")
        print(f"{name:18s} this: {r['this']:12,.0f}{extra}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
