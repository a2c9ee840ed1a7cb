#!/usr/bin/env python
"""The share of (camera, target) lines of sight that the occluders block, over evaluation
episodes of the occluder presets.

Lines of sight depend on the mounts and the targets' walk only, not on where the cameras point,
so the cameras stay at their home pose:

    python scripts/occlusion_share.py --presets n4m5-occ n6m6-occ --episodes 20
"""

from __future__ import annotations

import sys
from dataclasses import dataclass

from amot_mj.cli import arg, parse, run_main


@dataclass
class Args:
    """Print the blocked share of the lines of sight per preset."""

    presets: list[str] = arg(default_factory=lambda: ["n4m5-occ", "n6m6-occ"],
                             help="occluder presets")
    episodes: int = arg(20, "evaluation episodes per preset")


def main(argv=None) -> int:
    a = parse(Args, argv)
    import numpy as np

    from amot_mj.config import load_config
    from amot_mj.encoding import STAY
    from amot_mj.errors import UsageError
    from amot_mj.seeds import split_seeds
    from amot_mj.sim.simulation import Simulation
    from amot_mj.text import plural

    for name in a.presets:
        cfg = load_config(name)
        sim = Simulation(cfg)
        if sim.line_of_sight() is None:
            raise UsageError(f"preset {name!r} has no occluders")
        blocked = total = 0
        stay = np.full(sim.n, STAY, dtype=np.int64)  # hold the pose
        for seed in split_seeds("evaluation", None, a.episodes):
            sim.reset(np.random.default_rng(seed))
            for _ in range(cfg.episode_steps):
                sim.step(stay)
                los = sim.line_of_sight()
                blocked += int((~los).sum())
                total += los.size
        print(f"{name}: {100 * blocked / total:.1f}% of {total:,} lines of sight blocked "
              f"({plural(a.episodes, 'episode')} of {plural(cfg.episode_steps, 'step')})")
    return 0


if __name__ == "__main__":
    sys.exit(run_main(main))
