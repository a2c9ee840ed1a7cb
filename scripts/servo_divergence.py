#!/usr/bin/env python
"""Where MuJoCo's servos diverge: for each timestep, the smallest servo stiffness kp at which a
multi-camera arena stepped with random actions raises `PhysicsError` (MuJoCo's bad-acceleration
warning), and its stiffness ratio ``kp * timestep^2 / RIG_MIN_INERTIA``, beside the config's
limit on that ratio. The docs' divergence figures come from it.

    python scripts/servo_divergence.py --json results/servo_divergence.json

The config refuses a stiffness ratio above ``STABILITY_LIMIT``, so the script builds each arena
with a soft servo and then sets the stiffness in the compiled model, as a model edited after
validation would be.
"""

from __future__ import annotations

import json
import sys
from dataclasses import dataclass

from amot_mj.cli import arg, parse, run_main


@dataclass
class Args:
    """Smallest diverging servo stiffness per timestep, with random actions."""

    timesteps: list[float] = arg(default_factory=lambda: [0.005, 0.01, 0.02, 0.05],
                                 help="MuJoCo timesteps in seconds")
    kps: list[float] = arg(default_factory=lambda: [round(100 * 1.25 ** i) for i in range(40)],
                           help="servo stiffnesses to try, in increasing order (N m / rad; "
                                "default: 100 to 6e5 in steps of 1.25x)")
    preset: str = arg("n4m5", "config preset")
    steps: int = arg(300, "control steps per try")
    seed: int = arg(0, "seed of the resets and of the random actions")
    json: str | None = arg(None, "also write the rows as JSON here")


def diverges(preset: str, timestep: float, kp: float, steps: int, seed: int) -> bool:
    """Whether the arena at this timestep, its servos set to stiffness kp, raises PhysicsError
    within ``steps`` control steps of random actions."""
    import numpy as np

    from amot_mj.config import load_config
    from amot_mj.errors import PhysicsError
    from amot_mj.sim.simulation import Simulation

    built = 1.0  # soft enough for any timestep the config accepts
    sim = Simulation(load_config(preset, timestep=timestep, servo_kp=built))
    # a position servo: force = kp (setpoint - angle) - kv velocity, and the rig's dampratio 1
    # makes kv = 2 sqrt(kp * inertia), so kv scales with sqrt(kp)
    m = sim.model
    m.actuator_gainprm[:, 0] = kp
    m.actuator_biasprm[:, 1] = -kp
    m.actuator_biasprm[:, 2] *= (kp / built) ** 0.5
    sim.reset(np.random.default_rng(seed))
    rng = np.random.default_rng(seed + 1)
    try:
        for _ in range(steps):
            sim.step(rng.integers(0, 9, sim.n))
    except PhysicsError:
        return True
    return False


def main(argv=None) -> list[dict]:
    a = parse(Args, argv)
    from amot_mj.config import RIG_MIN_INERTIA, STABILITY_LIMIT
    from amot_mj.errors import UsageError
    from amot_mj.text import plural

    if list(a.kps) != sorted(a.kps) or min(a.kps) <= 0 or min(a.timesteps) <= 0:
        raise UsageError("--kps must be positive and increasing, --timesteps positive")
    rows = []
    for dt in a.timesteps:
        first = next((kp for kp in a.kps if diverges(a.preset, dt, kp, a.steps, a.seed)), None)
        clean = [kp for kp in a.kps if first is None or kp < first]
        rows.append({"timestep": dt,
                     "largest_accepted_kp": STABILITY_LIMIT * RIG_MIN_INERTIA / dt ** 2,
                     "last_clean_kp": clean[-1] if clean else None, "first_diverging_kp": first,
                     "ratio": None if first is None else first * dt ** 2 / RIG_MIN_INERTIA})
    print(f"{a.preset}, {plural(a.steps, 'control step')} of random actions, seed {a.seed}; "
          f"the config accepts kp * timestep^2 / {RIG_MIN_INERTIA} <= {STABILITY_LIMIT}")
    print("| timestep (s) | largest kp the config accepts | last kp that ran clean "
          "| first kp that diverged | its ratio |")
    print("|---|---|---|---|---|")
    for r in rows:
        clean = "-" if r["last_clean_kp"] is None else f"{r['last_clean_kp']:g}"
        first = "none tried" if r["first_diverging_kp"] is None else f"{r['first_diverging_kp']:g}"
        ratio = "-" if r["ratio"] is None else f"{r['ratio']:.1f}"
        print(f"| {r['timestep']:g} | {r['largest_accepted_kp']:.4g} | {clean} | {first} "
              f"| {ratio} |")
    if a.json:
        with open(a.json, "w") as f:
            json.dump({"preset": a.preset, "steps": a.steps, "seed": a.seed, "rows": rows}, f,
                      indent=1)
            f.write("\n")
    return rows


if __name__ == "__main__":
    sys.exit(run_main(main))
