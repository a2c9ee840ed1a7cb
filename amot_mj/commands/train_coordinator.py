"""Phase 2: train the coordinator on CoordinatorEnv over frozen executors."""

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
from amot_mj.train.settings import CoordinatorSettings


@lock_scope
def main(argv=None):
    """Run ``amot-mj train-coordinator`` with ``argv`` (default: the command line)."""
    a = parse(CoordinatorSettings, argv)
    check_training_args(a)
    if a.policy not in ("pairwise", "mlp"):
        raise UsageError(f"--policy {a.policy!r} is not pairwise or mlp")
    check_range("hidden", a.hidden, 1, 4096)
    for w in a.net_arch:
        check_range("net_arch", w, 1, 4096)
    check_range("n_steps", a.n_steps, 1, 1_000_000)
    if a.n_steps * a.n_envs < 2:  # SB3's PPO asserts it
        raise UsageError(f"--n-steps {a.n_steps} x --n-envs {a.n_envs} must be at least 2 (PPO "
                         "needs two steps per rollout)")
    check_range("batch_size", a.batch_size, 2, a.n_steps * a.n_envs)  # PPO asserts > 1
    if not 0.0 < a.learning_rate < 1.0 or not 0.0 <= a.gamma <= 1.0 or not 0.0 <= a.ent_coef <= 1.0:
        raise UsageError(f"--learning-rate {a.learning_rate} must be in (0, 1), --gamma "
                         f"{a.gamma} and --ent-coef {a.ent_coef} in [0, 1]")
    check_range("bc_decisions", a.bc_decisions, 0, 10_000_000)
    check_range("bc_epochs", a.bc_epochs, 1, 1000)
    from amot_mj.config import load_config
    from amot_mj.train.phases import summary_line, train_coordinator, write_summary

    cfg = load_config(a.preset, **config_overrides(a))
    run_dir = Path(a.runs_dir) / (a.run_name or f"coordinator_{cfg.name}")
    if not 0 <= a.workers <= a.n_envs:
        raise UsageError(f"--workers {a.workers} must be in 0..--n-envs ({a.n_envs})")
    if a.credit not in ("joint", "per-target"):
        raise UsageError(f"--credit {a.credit!r} is not joint or per-target")
    if a.credit == "per-target" and (a.policy != "pairwise" or a.bc_decisions):
        raise UsageError("--credit per-target needs --policy pairwise and no --bc-decisions")
    if a.mask_range and a.policy != "pairwise":
        raise UsageError("--mask-range needs --policy pairwise")
    hyper = {k: getattr(a, k) for k in ("policy", "hidden", "row_context", "mask_range",
                                        "net_arch", "ent_coef",
                                        "learning_rate", "gamma", "n_steps", "batch_size")}
    if a.credit != "joint":
        hyper["credit"] = a.credit
    if a.bc_decisions:
        hyper.update(bc_decisions=a.bc_decisions, bc_epochs=a.bc_epochs)
    keep_locked(run_dir)  # until summary.json is written
    res = train_coordinator(cfg, Path(a.executors), run_dir, a.total_steps, n_envs=a.n_envs,
                            seed=a.seed, hyper=hyper, batch=a.batch, **run_options(a))
    write_summary(run_dir, res)
    print(summary_line(f"coordinator {cfg.name} -> {run_dir}", res), flush=True)


if __name__ == "__main__":
    sys.exit(run_main(main))
