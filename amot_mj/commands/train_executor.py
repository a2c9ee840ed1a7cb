"""Phase 1: train the executor model for k targets (one sub-run per k) on ExecutorEnv."""

from __future__ import annotations

import sys
from dataclasses import dataclass
from pathlib import Path

from amot_mj.cli import (
    arg,
    check_range,
    check_training_args,
    config_overrides,
    parse,
    run_main,
    run_options,
    set_arg,
)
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
    n_envs: int = arg(8, "parallel environment copies")
    workers: int = arg(0, "processes that step the copies (0: all in this process; 2 on a "
                          "2-core machine for one run; the same results either way)")
    batch: bool = arg(True, "step the in-process copies as one batch (ExecutorVecEnv: the same "
                      "numbers as one by one, ~1.5x faster runs); --no-batch: one by one")
    seed: int = arg(0, "training seed")
    episode_steps: int = arg(200, "executor episode length (control steps)")
    set: list[str] = set_arg()
    targets: str = arg("anywhere", "initial targets: anywhere, coverable (a set one pose covers) "
                       "or mixed (config field executor_targets)")
    beta: float | None = arg(None, "movement cost weight of the executor reward (eq. 3; default: "
                             "the preset's, 0.01)")
    alpha: float | None = arg(None, "alpha_max of eq. 4-5 as a multiple of the half FoV "
                              "(default 1)")
    cover_bonus: float | None = arg(None, "beyond the paper: weight lambda of the share of the k "
                                    "targets covered, added to eq. 3-5 (default 0: eq. 3-5 alone)")
    learning_rate: float = arg(3e-4, "Adam learning rate of PPO (or DQN)")
    bc_steps: int = arg(0, "warm start: first imitate the scripted tracker on this many "
                        "demonstration steps (they count toward the budget), then PPO")
    bc_epochs: int = arg(20, "behaviour-cloning epochs over the demonstrations")
    bc_centre: str = arg("mean", "what the cloned tracker centres: the targets' mean (the "
                         "scripted tracker) or their midrange (keeps the outermost in view)")
    bc_noise: float = arg(0.3, "share of demonstration steps that execute a random action "
                          "(labelled with the tracker's)")
    checkpoint_every: int = arg(20_000, "steps between atomic checkpoints")
    eval_every: int = arg(25_000, "steps between best-model evaluations")
    eval_episodes: int = arg(5, "validation episodes per evaluation")
    net_arch: list[int] = arg(default_factory=lambda: [64, 64], help="hidden layer sizes")
    resume: bool = arg(False, "continue an interrupted run from its latest checkpoint")
    progress: bool = arg(True, "show a progress bar")
    stop_after: int | None = arg(None, "stop after this many new steps (testing interruption)")


def main(argv=None):
    """Run ``amot-mj train-executor`` with ``argv`` (default: the command line)."""
    a = parse(Args, argv)
    check_training_args(a)
    for k in a.k:
        check_range("k", k, 1, 8)
    if a.algo not in ("ppo", "dqn"):
        raise UsageError(f"--algo {a.algo!r} is not ppo or dqn")
    if a.bc_steps and a.algo != "ppo":
        raise UsageError("--bc-steps needs --algo ppo (an actor-critic policy)")
    check_range("bc_steps", a.bc_steps, 0, 10_000_000)
    check_range("bc_epochs", a.bc_epochs, 1, 1000)
    from amot_mj.control import CENTRES

    if a.bc_centre not in CENTRES:
        raise UsageError(f"--bc-centre {a.bc_centre!r} is not one of {', '.join(CENTRES)}")
    if a.bc_centre != "mean" and not a.bc_steps:
        raise UsageError(f"--bc-centre {a.bc_centre} chooses the cloned tracker; it needs "
                         "--bc-steps N > 0 (cloning is off by default)")
    if not 0.0 <= a.bc_noise < 1.0:
        raise UsageError(f"--bc-noise {a.bc_noise} must be in [0, 1)")
    if not 0 <= a.workers <= a.n_envs:
        raise UsageError(f"--workers {a.workers} must be in 0..--n-envs ({a.n_envs})")
    if not 0.0 < a.learning_rate < 1.0:
        raise UsageError(f"--learning-rate {a.learning_rate} must be in (0, 1)")
    from amot_mj.config import load_config
    from amot_mj.train.phases import summary_line, train_executor, write_summary

    cfg = load_config(a.preset, **config_overrides(a, {
        "episode_steps": "episode_steps", "targets": "executor_targets", "beta": "beta",
        "alpha": "executor_alpha", "cover_bonus": "executor_cover_bonus"}))
    hyper = {"net_arch": a.net_arch, "learning_rate": a.learning_rate}
    if a.bc_steps:
        hyper.update(bc_steps=a.bc_steps, bc_epochs=a.bc_epochs, bc_noise=a.bc_noise)
        if a.bc_centre != "mean":  # the default stays out of hyper: earlier runs resume unchanged
            hyper["bc_centre"] = a.bc_centre
    for k in a.k:
        run_dir = Path(a.runs_dir) / a.run_name / f"k{k}"
        res = train_executor(cfg, k, run_dir, a.total_steps, algo=a.algo, n_envs=a.n_envs,
                             seed=a.seed, hyper=hyper, batch=a.batch, **run_options(a))
        write_summary(run_dir, res)
        print(summary_line(f"executor k={k} -> {run_dir}", res), flush=True)


if __name__ == "__main__":
    sys.exit(run_main(main))
