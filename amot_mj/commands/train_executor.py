"""Phase 1: train the executor model for k targets (one sub-run per k) on ExecutorEnv."""

from __future__ import annotations

import sys
from pathlib import Path

from amot_mj.cli import (
    check_range,
    check_training_args,
    config_overrides,
    parse,
    run_main,
    run_options,
)
from amot_mj.errors import UsageError
from amot_mj.locks import keep_locked, lock_scope
from amot_mj.train.settings import ExecutorSettings


@lock_scope
def main(argv=None):
    """Run ``amot-mj train-executor`` with ``argv`` (default: the command line)."""
    a = parse(ExecutorSettings, argv)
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
        keep_locked(run_dir)  # until summary.json is written
        res = train_executor(cfg, k, run_dir, a.total_steps, algo=a.algo, n_envs=a.n_envs,
                             seed=a.seed, hyper=hyper, batch=a.batch, **run_options(a))
        write_summary(run_dir, res)
        print(summary_line(f"executor k={k} -> {run_dir}", res), flush=True)


if __name__ == "__main__":
    sys.exit(run_main(main))
