"""Phase 2: train the coordinator on CoordinatorEnv over frozen executors."""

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
    """Train the coordinator of one preset; saves under runs/<run_name>/."""

    preset: str = arg("n4m5", "config preset or YAML path")
    set: list[str] = set_arg()
    executors: str = arg("runs/executors", "folder of executor runs (k1/ k2/ ...) or shipped k*.pt")
    run_name: str | None = arg(None, "run folder name (default: coordinator_<preset>)")
    runs_dir: str = arg("runs", "where run folders live")
    total_steps: int = arg(40_000, "coordinator decisions (each = coordinator_period control steps)")
    n_envs: int = arg(4, "parallel environment copies")
    workers: int = arg(0, "processes that step the copies (0: all in this process; 2 on a "
                          "2-core machine for one run; the same results either way)")
    batch: bool = arg(True, "step the in-process copies' physics and sensing as one batch "
                      "(CoordinatorVecEnv: the same numbers as one by one); --no-batch: one by "
                      "one")
    seed: int = arg(0, "training seed")
    checkpoint_every: int = arg(4_000, "decisions between atomic checkpoints")
    eval_every: int = arg(4_000, "decisions between best-model evaluations")
    eval_episodes: int = arg(4, "validation episodes per evaluation")
    policy: str = arg("pairwise", "pairwise (structured, shared per camera-target pair) or mlp")
    hidden: int = arg(64, "hidden width of the pairwise policy")
    row_context: bool = arg(False, "pairwise policy also sees camera i's whole row rp_{i,:}")
    credit: str = arg("joint", "policy-gradient credit: joint (SB3 PPO, one advantage for every "
                      "bit) or per-target (each bit g_ij learns from target j's advantage; "
                      "amot_mj/train/factored.py)")
    mask_range: bool = arg(False, "pairwise policy never assigns a target beyond a camera's range "
                           "(plus one period's walk)")
    net_arch: list[int] = arg(default_factory=lambda: [128, 128], help="hidden sizes (mlp policy)")
    learning_rate: float = arg(3e-4, "Adam learning rate")
    gamma: float = arg(0.95, "discount per coordinator decision")
    n_steps: int = arg(128, "PPO rollout length per environment copy")
    batch_size: int = arg(128, "PPO minibatch size")
    ent_coef: float = arg(0.0, "PPO entropy bonus")
    bc_decisions: int = arg(0, "variant: first imitate the Oracle's assignment on this many "
                            "decisions (behaviour cloning), then PPO; 0 = the paper's recipe")
    bc_epochs: int = arg(20, "behaviour-cloning epochs over the demonstrations")
    resume: bool = arg(False, "continue an interrupted run from its latest checkpoint")
    progress: bool = arg(True, "show a progress bar")
    stop_after: int | None = arg(None, "stop after this many new steps (testing interruption)")


def main(argv=None):
    """Run ``amot-mj train-coordinator`` with ``argv`` (default: the command line)."""
    a = parse(Args, argv)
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
    res = train_coordinator(cfg, Path(a.executors), run_dir, a.total_steps, n_envs=a.n_envs,
                            seed=a.seed, hyper=hyper, batch=a.batch, **run_options(a))
    write_summary(run_dir, res)
    print(summary_line(f"coordinator {cfg.name} -> {run_dir}", res), flush=True)


if __name__ == "__main__":
    sys.exit(run_main(main))
