#!/usr/bin/env python
"""Time the single environments of this checkout against those of another commit.

    python scripts/bench_commits.py --against d49d7d9 --presets n6m6 --rounds 3

checks the commit out into a temporary git worktree, then runs the measurement in a fresh process
for this checkout and for the commit in turn, ``--rounds`` times each, alternating (so a noisy
stretch of a shared machine hits both alike). Each measurement times MultiCameraEnv,
ExecutorEnv(k=2) and CoordinatorEnv against their floors with the interleaved pairs of
`amot_mj.bench` (``--pairs`` pairs of ``--steps`` steps; the median of the pairs' ratios), using
each tree's own envs and floors (the floors are the same loop in both: ``mj_step`` with the
substeps and each tree's own sensing core, so a faster sensing core speeds up the floor too). It
prints each env's ratio to its floor in every round and the median over rounds for both trees,
the env's own steps per second (median of the pairs) this tree over the other's, and with
``--json`` the whole record.
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
ENVS = ("MultiCameraEnv", "ExecutorEnv(k=2)", "CoordinatorEnv")


def measure(presets: list[str], steps: int, pairs: int) -> dict:
    """Each env's median ratio to its floor over ``pairs`` interleaved pairs (this process's
    ``amot_mj``)."""
    import numpy as np
    import torch

    from amot_mj.bench import subjects
    from amot_mj.bench.floors import floor_fn, visited_frames
    from amot_mj.config import load_config

    torch.set_num_threads(1)
    out = {}
    for preset in presets:
        cfg = load_config(preset)
        for name, make, per_step, n in [
            ("MultiCameraEnv", subjects.bench_multi, 1, steps),
            ("ExecutorEnv(k=2)", subjects.bench_executor, 1, steps),
            ("CoordinatorEnv", subjects.bench_coordinator, cfg.coordinator_period,
             max(steps // cfg.coordinator_period, 1)),
        ]:
            env, run = make(cfg, n, pairs)
            frames = visited_frames(env, run, n)
            recon = name == "MultiCameraEnv" and cfg.detector == "projection"
            executor = (subjects.scripted_executor_arithmetic(env) if name == "CoordinatorEnv"
                        else None)
            floor = floor_fn(env.sim, frames, per_step, recon, executor)
            ratios, env_s = [], []
            for _ in range(pairs):
                t0 = time.perf_counter()
                run(n)
                t1 = time.perf_counter()
                floor(n)
                ratios.append((t1 - t0) / (time.perf_counter() - t1))
                env_s.append(t1 - t0)
            out.setdefault(name, {})[preset] = {
                "ratio": float(np.median(ratios)),
                "env_steps_per_s": float(n * per_step / np.median(env_s))}
    return out


def run_tree(tree: Path, args) -> dict:
    env = {**os.environ, "PYTHONPATH": str(tree), "MUJOCO_GL": os.environ.get("MUJOCO_GL", "egl")}
    cmd = [sys.executable, str(Path(__file__).resolve()), "--measure", "--presets", *args.presets,
           "--steps", str(args.steps), "--pairs", str(args.pairs)]
    res = subprocess.run(cmd, env=env, cwd=tree, capture_output=True, text=True, check=False)
    if res.returncode:
        raise SystemExit(f"error: the measurement in {tree} failed:\n{res.stderr[-2000:]}")
    return json.loads(res.stdout)


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    p.add_argument("--against", help="the commit to compare with (a git revision)")
    p.add_argument("--presets", nargs="+", default=["n6m6"])
    p.add_argument("--steps", type=int, default=300)
    p.add_argument("--pairs", type=int, default=31)
    p.add_argument("--rounds", type=int, default=3)
    p.add_argument("--json", action="store_true")
    p.add_argument("--measure", action="store_true", help=argparse.SUPPRESS)
    a = p.parse_args(argv)
    if a.measure:
        print(json.dumps(measure(a.presets, a.steps, a.pairs)))
        return 0
    if not a.against:
        p.error("--against REV is needed")
    with tempfile.TemporaryDirectory() as tmp:
        tree = Path(tmp) / "against"
        subprocess.run(["git", "-C", str(ROOT), "worktree", "add", "--detach", str(tree),
                        a.against], check=True, capture_output=True)
        try:
            rounds = {"this": [], a.against: []}
            for _ in range(a.rounds):
                rounds["this"].append(run_tree(ROOT, a))
                rounds[a.against].append(run_tree(tree, a))
        finally:
            subprocess.run(["git", "-C", str(ROOT), "worktree", "remove", "--force", str(tree)],
                           check=False, capture_output=True)
    import numpy as np

    table = {}
    for name in ENVS:
        for preset in a.presets:
            row = {k: [r[name][preset]["ratio"] for r in v] for k, v in rounds.items()}
            speed = {k: [r[name][preset]["env_steps_per_s"] for r in v] for k, v in rounds.items()}
            med = {k: float(np.median(v)) for k, v in row.items()}
            fast = {k: float(np.median(v)) for k, v in speed.items()}
            table.setdefault(name, {})[preset] = {
                "rounds": row, "median": med, "this_over_against": med["this"] / med[a.against],
                "env_steps_per_s": speed,
                "speed_this_over_against": fast["this"] / fast[a.against]}
    if a.json:
        print(json.dumps({"against": a.against, "steps": a.steps, "pairs": a.pairs,
                          "results": table}, indent=2))
        return 0
    print(f"{'environment':18s} {'preset':7s} {'ratio to floor, this checkout':>32s} "
          f"{'at ' + a.against:>28s} {'this / that':>11s} {'steps/s, this / that':>21s}")
    for name, rows in table.items():
        for preset, r in rows.items():
            this = " ".join(f"{x:.3f}" for x in r["rounds"]["this"])
            that = " ".join(f"{x:.3f}" for x in r["rounds"][a.against])
            print(f"{name:18s} {preset:7s} {this:>32s} {that:>28s} {r['this_over_against']:11.3f} "
                  f"{r['speed_this_over_against']:21.3f}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
