"""Evaluate methods on a preset: VDM2C / M2C / coverage mean +- std (x100), printed and as JSON."""

from __future__ import annotations

import sys
from dataclasses import dataclass

from amot_mj.cli import arg, parse, run_main
from amot_mj.evaluate import evaluate, format_result, write_json


@dataclass
class Args:
    """Evaluate one or more methods on one preset."""

    preset: str = arg("n4m5", "preset name (n4m5 n4m6 n4m7 n6m5 n6m6) or a YAML config path")
    methods: list[str] = arg(default_factory=lambda: ["greedy", "oracle"],
                             help="methods: greedy oracle hrl mappo maddpg hrl-oracle-assign "
                                  "scripted-oracle-assign midrange-oracle-assign scripted-pair-assign")
    episodes: int = arg(20, "evaluation episodes per method")
    split: str = arg("evaluation", "seed range: evaluation (reported results, from 1,000,000) or "
                     "validation (development choices, from 900,000); see amot_mj/seeds.py")
    seed: int | None = arg(None, "first seed (default: the start of the split's range)")
    episode_steps: int | None = arg(None, "override the episode length (control steps)")
    path: str | None = arg(None, "run or policy folder for a trained method (default: shipped)")
    out: str | None = arg(None, "write the results as JSON here")
    progress: bool = arg(True, "show progress bars")


def main(argv=None) -> list[dict]:
    """Run ``amot-mj evaluate`` with ``argv`` (default: the command line)."""
    a = parse(Args, argv)
    overrides = {} if a.episode_steps is None else {"episode_steps": a.episode_steps}
    from amot_mj import seeds
    from amot_mj.config import load_config
    from amot_mj.errors import UsageError
    from amot_mj.policies import METHODS

    cfg = load_config(a.preset, **overrides)
    seed = seeds.split_seeds(a.split, a.seed, a.episodes).start  # fails before any work
    unknown = sorted(set(a.methods) - set(METHODS))
    if unknown:
        raise UsageError(f"unknown method(s) {unknown}; available: {list(METHODS)}")
    results = []
    for m in a.methods:
        r = evaluate(cfg, m, a.episodes, seed, path=a.path, progress=a.progress, split=a.split)
        print(format_result(r), flush=True)
        results.append(r)
    if a.out:
        write_json({"preset": cfg.name, "config": cfg.to_dict(), "results": results}, a.out)
        print(f"wrote {a.out}")
    return results


if __name__ == "__main__":
    sys.exit(run_main(main))
