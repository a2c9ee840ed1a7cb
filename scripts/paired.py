#!/usr/bin/env python
"""Paired comparison of two methods on the same episodes: A minus B, per preset, with a 95% BCa
bootstrap interval (scipy). For development choices use --split validation (the default).

    python scripts/paired.py hrl-oracle-assign scripted-oracle-assign --a-path runs/executors \\
        --episodes 50
"""

from __future__ import annotations

import sys
from dataclasses import dataclass

from amot_mj.cli import arg, parse, run_main


@dataclass
class Args:
    """VDM2C of method A minus method B, paired on the same seeds, per preset."""

    a: str = arg(help="method A (a name of amot_mj.policies.METHODS)")
    b: str = arg(help="method B")
    a_path: str | None = arg(None, "run or policy folder of A (default: the shipped policy)")
    b_path: str | None = arg(None, "run or policy folder of B (default: the shipped policy)")
    presets: list[str] = arg(default_factory=lambda: ["n4m5", "n4m6", "n4m7", "n6m5", "n6m6"],
                             help="presets")
    episodes: int = arg(50, "paired episodes per preset")
    split: str = arg("validation", "seed range: validation (development) or evaluation")
    out: str | None = arg(None, "write every per-episode score and the summary as JSON here")
    progress: bool = arg(False, "show progress bars")


def main(argv=None) -> dict:
    a = parse(Args, argv)
    import numpy as np

    from amot_mj import seeds
    from amot_mj.config import load_config
    from amot_mj.errors import UsageError
    from amot_mj.evaluate import evaluate
    from amot_mj.io import atomic_write_json
    from amot_mj.policies import METHODS
    from amot_mj.report import paired_ci

    first = seeds.split_seeds(a.split, None, a.episodes).start
    unknown = sorted({a.a, a.b} - set(METHODS))
    if unknown:
        raise UsageError(f"unknown method(s) {unknown}; available: {list(METHODS)}")
    out = {"a": a.a, "a_path": a.a_path, "b": a.b, "b_path": a.b_path, "split": a.split,
           "episodes": a.episodes, "first_seed": first, "presets": {}}
    for preset in a.presets:
        cfg = load_config(preset)
        ra = evaluate(cfg, a.a, a.episodes, first, path=a.a_path, progress=a.progress, split=a.split)
        rb = evaluate(cfg, a.b, a.episodes, first, path=a.b_path, progress=a.progress, split=a.split)
        va = 100 * np.array(ra["per_episode"]["vdm2c"])
        vb = 100 * np.array(rb["per_episode"]["vdm2c"])
        mean, low, high = paired_ci(va - vb)
        out["presets"][preset] = {"a": va.tolist(), "b": vb.tolist(), "a_mean": float(va.mean()),
                                  "b_mean": float(vb.mean()), "diff": [mean, low, high]}
        print(f"{preset}: A {va.mean():6.2f}  B {vb.mean():6.2f}  A - B {mean:+.2f} "
              f"[{low:+.2f}, {high:+.2f}]", flush=True)
    if a.out:
        atomic_write_json(a.out, out)
        print(f"wrote {a.out}")
    return out


if __name__ == "__main__":
    sys.exit(run_main(main))
