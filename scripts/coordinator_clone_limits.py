#!/usr/bin/env python
"""What bounds HRL + imitation's clone of the Oracle's assignment (the ``hrl_bc`` coordinator):
the same demonstrations and stopping rule as ``amot-mj train-coordinator --bc-decisions``, then

- **held out**: the share of assignment bits and of whole assignments the clone matches on the
  held-out demonstrations, its bits set where the Oracle's are clear and clear where they
  are set, and how near the Oracle's choice was to a tie there (`OracleSolver.last_margin`: its
  VDM2C above the best other combination of maximal coverage patterns), with the whole
  assignments matched where the margin is below and above ``--near`` points;
- **capacity**: the same clone at twice the width;
- **DAgger**: half the demonstrations from the Oracle's own episodes, the other half from
  episodes the first clone drives (the Oracle labels every state), cloned afresh under the
  same rule and the same number of demonstrations;

each clone's VDM2C beside the teacher's (the Oracle's assignment, the frozen executors tracking
it) on the same validation episodes as the trainer's before-RL report.

    python scripts/coordinator_clone_limits.py --preset n4m5 --decisions 10000 \\
        --out results/clone_limits_hrl_bc.json
"""

from __future__ import annotations

import sys
from dataclasses import dataclass

from amot_mj.cli import arg, check_out, check_range, parse, run_main
from amot_mj.errors import UsageError

VARIANTS = ("bc", "wide", "dagger")


@dataclass
class Args:
    """Clone the Oracle's assignment three ways; held-out agreement, regret and score of each."""

    preset: str = arg("n4m5", "config preset or YAML path")
    executors: str = arg("assets/policies/executors_table1/seed0", "the frozen executors")
    decisions: int = arg(10_000, "demonstration decisions of every clone (the last tenth held "
                         "out)")
    hidden: int = arg(64, "hidden width of the pairwise coordinator (capacity: twice this)")
    learning_rate: float = arg(3e-4, "cloning learning rate (the coordinator's PPO rate, as "
                               "the trainer clones)")
    seed: int = arg(0, "training seed of the demonstrations and the clones")
    episodes: int = arg(10, "validation episodes of every score")
    variants: list[str] = arg(default_factory=lambda: list(VARIANTS),
                              help="the clones to train: bc, wide (twice the width), dagger")
    near: float = arg(0.5, "a margin below this many VDM2C points is a near tie")
    out: str | None = arg(None, "write the results as JSON here")


def held_out_stats(model, obs, act, margin, near: float) -> dict:
    """Agreement of the clone's deterministic assignment with the Oracle's on held-out states.

    Args:
        model: The SB3 PPO clone.
        obs: (N, 3nm) held-out global states.
        act: (N, nm) the Oracle's assignments there.
        margin: (N,) the Oracle's margins there (fractions of VDM2C).
        near: The near-tie margin, in VDM2C points.

    Returns:
        ``bits_matched``, ``assignments_matched`` (shares of bits and of whole assignments),
        ``extra_bits`` and ``missing_bits`` (shares of all bits: set by the clone where the
        Oracle's is clear, and clear where it is set), ``matched_near`` and ``matched_far``
        (whole assignments matched where the margin is below and at least ``near``).
    """
    import numpy as np

    pred = np.asarray(model.predict(obs, deterministic=True)[0]).reshape(act.shape) > 0
    oracle = act > 0
    whole = (pred == oracle).all(axis=1)
    close = 100 * margin < near
    return {"matched_near": float(whole[close].mean()) if close.any() else None,
            "matched_far": float(whole[~close].mean()) if (~close).any() else None,
            "bits_matched": float((pred == oracle).mean()),
            "assignments_matched": float((pred == oracle).all(axis=1).mean()),
            "extra_bits": float((pred & ~oracle).mean()),
            "missing_bits": float((~pred & oracle).mean())}


def pct(share) -> str:
    """A share as a 6-wide percentage, or a dash where there is none."""
    return f"{'-':>6}" if share is None else f"{100 * share:>5.1f}%"


def main(argv=None) -> dict:
    a = parse(Args, argv)
    check_range("decisions", a.decisions, 20, 10_000_000)
    check_range("hidden", a.hidden, 1, 2048)
    check_range("episodes", a.episodes, 1, 10_000)
    bad = sorted(set(a.variants) - set(VARIANTS))
    if bad or not a.variants:
        raise UsageError(f"--variants {a.variants}: choose one or more of {', '.join(VARIANTS)}")
    if a.out is not None:
        check_out("out", a.out, (".json",))
    import tempfile
    from pathlib import Path

    import numpy as np
    from stable_baselines3.common.vec_env import DummyVecEnv

    from amot_mj import threads
    from amot_mj.config import load_config
    from amot_mj.envs import CoordinatorEnv
    from amot_mj.policies.hierarchical import ExecutorBank
    from amot_mj.policies.oracle import OracleSolver
    from amot_mj.train import cloning
    from amot_mj.train.imitation import behaviour_clone, collect_oracle_decisions
    from amot_mj.train.sb3 import make_model

    threads.for_training()
    cfg = load_config(a.preset)
    bank = ExecutorBank.load(Path(a.executors), cfg)
    env = CoordinatorEnv(cfg, bank)
    n, m = env.sim.n, env.sim.m
    ep = cloning.validation_seeds(a.episodes)
    solver = OracleSolver(env.sim)

    def oracle_act(obs):
        solver.solve(env.sim.target_pos.copy())
        return solver.last_assignment.reshape(-1).astype(np.int8)

    def score(act) -> float:
        return 100 * float(np.mean(cloning.episode_means(env, act, ep)))  # VDM2C (%)

    def clone(demos, hidden: int):
        hyper = {"policy": "pairwise", "row_context": True, "hidden": hidden, "n_cameras": n,
                 "n_targets": m, "learning_rate": a.learning_rate, "batch_size": 256}
        with tempfile.TemporaryDirectory() as tb:
            model = make_model("ppo", DummyVecEnv([lambda: CoordinatorEnv(cfg, bank)]), hyper,
                               a.seed, Path(tb))
        rec = behaviour_clone(model.policy, *demos, lr=a.learning_rate, seed=a.seed)
        kept = rec["epoch_kept"]
        return model, {"epochs_run": rec["epochs_run"], "epoch_kept": kept,
                       "train_loss": rec["train_loss"][kept - 1],
                       "heldout_loss": rec["heldout_loss"][kept - 1]}

    def greedy(model):
        return lambda o: model.predict(o, deterministic=True)[0]

    def dagger(first) -> dict:
        """Half the demonstrations on the Oracle's episodes, half on the first clone's."""
        half = a.decisions // 2
        own = collect_oracle_decisions(cfg, bank, half, a.seed)
        visited = collect_oracle_decisions(cfg, bank, a.decisions - half, a.seed,
                                           driver=greedy(first), first_episode=10_000)
        mixed = tuple(np.concatenate([x, y]) for x, y in zip(own, visited, strict=True))
        model, rec = clone(mixed, a.hidden)
        return {"dagger (half on the clone's states)": {
            **rec, **held_out_stats(model, *held), "score": score(greedy(model))}}

    out = {"preset": cfg.name, "executors": a.executors, "decisions": a.decisions,
           "hidden": a.hidden, "learning_rate": a.learning_rate, "seed": a.seed,
           "episodes": a.episodes, "teacher": score(oracle_act), "clones": {}}
    margins: list = []
    demos = collect_oracle_decisions(cfg, bank, a.decisions, a.seed, margins=margins)
    cut = cloning.holdout_split(len(demos[0]))
    margin = np.array(margins[cut:])
    held = (demos[0][cut:], demos[1][cut:], margin, a.near)
    finite = margin[np.isfinite(margin)]
    out["held_out_margin"] = {"single_share": float((~np.isfinite(margin)).mean()),
                              "median_points": float(100 * np.median(finite)) if len(finite)
                              else None,
                              "near_share": float((100 * margin < a.near).mean()),
                              "near_points": a.near}
    first = None
    for key, name, hidden in (("bc", "bc", a.hidden), ("wide", "bc, twice the width",
                                                       2 * a.hidden)):
        if key not in a.variants and not (key == "bc" and "dagger" in a.variants):
            continue
        model, rec = clone(demos, hidden)
        out["clones"][name] = {**rec, **held_out_stats(model, *held),
                               "score": score(greedy(model))}
        first = model if key == "bc" else first
    if "dagger" in a.variants:
        out["clones"].update(dagger(first))
    print(f"teacher (the Oracle's assignment): {out['teacher']:.2f}; held-out decisions within "
          f"{a.near} points of a tie: {100 * out['held_out_margin']['near_share']:.1f}%; with one "
          f"combination only: {100 * out['held_out_margin']['single_share']:.1f}%; median margin "
          f"of the others {out['held_out_margin']['median_points']} points")
    print(f"{'clone':<36} {'kept':>5} {'held-out NLL':>12} {'bits':>6} {'whole':>6} "
          f"{'extra':>6} {'missing':>7} {'near':>6} {'far':>6} {'score':>6} {'gap':>6}")
    for k, r in out["clones"].items():
        print(f"{k:<36} {r['epoch_kept']:>5} {r['heldout_loss']:>12.4f} "
              f"{100 * r['bits_matched']:>5.1f}% {100 * r['assignments_matched']:>5.1f}% "
              f"{100 * r['extra_bits']:>5.1f}% {100 * r['missing_bits']:>6.1f}% {pct(r['matched_near'])} {pct(r['matched_far'])} {r['score']:>6.2f} {out['teacher'] - r['score']:>6.2f}")
    if a.out is not None:
        from amot_mj.io import atomic_write_json

        atomic_write_json(Path(a.out), out)
    return out


if __name__ == "__main__":
    sys.exit(run_main(main))
