#!/usr/bin/env python
"""Wall time of the Oracle's evaluation per control step on each layout (its exact search over
every camera's grid poses grows with the layout), after one warm-up episode:

    python scripts/oracle_time.py --layouts n6m6 n8m10 n8m10-random --episodes 2 --steps 60

Each figure is one evaluation's wall time over its episodes x steps: the whole step (simulation,
sensing and the search), on one thread, so it moves with the machine's load.
"""

from __future__ import annotations

import sys
from dataclasses import dataclass

from amot_mj.cli import arg, parse, run_main


@dataclass
class Args:
    """Milliseconds per control step of the Oracle's evaluation, per layout."""

    layouts: list[str] = arg(default_factory=lambda: ["n6m6", "n8m10", "n8m10-random"],
                             help="presets or layout names")
    episodes: int = arg(2, "episodes per layout")
    steps: int = arg(60, "control steps per episode")


def main(argv=None) -> dict:
    a = parse(Args, argv)
    import time

    from amot_mj.config import load_config
    from amot_mj.errors import UsageError
    from amot_mj.evaluate import evaluate

    if a.episodes < 1 or a.steps < 1:
        raise UsageError("--episodes and --steps must be at least 1")
    cfgs = {name: load_config(name, episode_steps=a.steps) for name in a.layouts}  # fail first
    evaluate(load_config("n4m5", episode_steps=5), "oracle", 1, progress=False)  # warm-up
    out = {}
    for name, cfg in cfgs.items():
        t = time.perf_counter()
        evaluate(cfg, "oracle", a.episodes, progress=False)
        out[name] = (time.perf_counter() - t) / (a.episodes * a.steps) * 1000
        print(f"{name}: {out[name]:.1f} ms a control step", flush=True)
    return out


if __name__ == "__main__":
    sys.exit(run_main(main))
