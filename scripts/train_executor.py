#!/usr/bin/env python
"""Phase 1: train the executor model for k targets (one sub-run per k) on ExecutorEnv."""

from __future__ import annotations

import sys
from dataclasses import dataclass
from pathlib import Path

from amot_mj.cli import arg, check_range, check_training_args, parse, run_main, run_options
from amot_mj.errors import UsageError


@dataclass
class Args:
    """Train executors for k = 1..K targets; each under runs/<run_name>/k<k>/."""

    k: list[int] = arg(default_factory=lambda: [1, 2, 3], help="numbers of targets to train for")
    preset: str = arg("n4m5", "config preset or YAML (executors use its optics and ranges only)")
    run_name: str = arg("executors", "run folder name under --runs-dir")
    runs_dir: str = arg("runs", "where run folders live")
    total_steps: int = arg(300_000, "environment steps per executor model")
    algo: str = arg("ppo", "ppo or dqn")
    n_envs: int = arg(8, "parallel environment copies (in-process)")
    seed: int = arg(0, "training seed")
    episode_steps: int = arg(200, "executor episode length (control steps)")
    targets: str = arg("anywhere", "initial targets: anywhere, coverable (a set one pose covers) "
                       "or mixed (config field executor_targets)")
    beta: float | None = arg(None, "movement cost weight of the executor reward (eq. 3; default: "
                             "the preset's, 0.01)")
    alpha: float | None = arg(None, "alpha_max of eq. 4-5 as a multiple of the half FoV "
                              "(default 1)")
    checkpoint_every: int = arg(20_000, "steps between atomic checkpoints")
    eval_every: int = arg(25_000, "steps between best-model evaluations")
    eval_episodes: int = arg(5, "validation episodes per evaluation")
    net_arch: list[int] = arg(default_factory=lambda: [64, 64], help="hidden layer sizes")
    resume: bool = arg(False, "continue an interrupted run from its latest checkpoint")
    progress: bool = arg(True, "show a progress bar")
    stop_after: int | None = arg(None, "stop after this many new steps (testing interruption)")


def main(argv=None):
    a = parse(Args, argv)
    check_training_args(a)
    for k in a.k:
        check_range("k", k, 1, 8)
    if a.algo not in ("ppo", "dqn"):
        raise UsageError(f"--algo {a.algo!r} is not ppo or dqn")
    from amot_mj.config import load_config
    from amot_mj.train.phases import summary_line, train_executor, write_summary

    cfg = load_config(a.preset, episode_steps=a.episode_steps, executor_targets=a.targets,
                      **({} if a.beta is None else {"beta": a.beta}),
                      **({} if a.alpha is None else {"executor_alpha": a.alpha}))
    for k in a.k:
        run_dir = Path(a.runs_dir) / a.run_name / f"k{k}"
        res = train_executor(cfg, k, run_dir, a.total_steps, algo=a.algo, n_envs=a.n_envs,
                             seed=a.seed, hyper={"net_arch": a.net_arch}, **run_options(a))
        write_summary(run_dir, res)
        print(summary_line(f"executor k={k} -> {run_dir}", res), flush=True)


if __name__ == "__main__":
    sys.exit(run_main(main))
