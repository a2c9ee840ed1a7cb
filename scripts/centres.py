#!/usr/bin/env python
"""What the executor reward prefers against what VDM2C prefers: the scripted tracker centring
its targets' mean or their midrange, both given the Oracle's assignment (validation seeds).

For each preset and centre, prints the VDM2C and the executor reward of eq. 3-5 (reward_h +
reward_v, no cost term) averaged over every (camera, step) with at least one assigned target,
and the share of assigned (camera, target) pairs that the camera covers::

    python scripts/centres.py --presets n4m5 n4m7 --episodes 20 --out results/recipe_development/centres.json
"""

from __future__ import annotations

import sys
from dataclasses import dataclass

from amot_mj.cli import arg, check_range, parse, run_main


@dataclass
class Args:
    """Mean against midrange centring, given the Oracle's assignment."""

    presets: list[str] = arg(default_factory=lambda: ["n4m5", "n4m6", "n4m7", "n6m5", "n6m6"],
                             help="presets")
    episodes: int = arg(20, "validation episodes per preset and centre")
    out: str | None = arg(None, "write the figures as JSON here")


# centre -> the diagnostic whose scripted tracker centres so, given the Oracle's assignment
DIAGNOSTIC = {"mean": "scripted-oracle-assign", "midrange": "midrange-oracle-assign"}


def measure(preset: str, centre: str, episodes: int) -> dict:
    import numpy as np

    from amot_mj import seeds
    from amot_mj.config import load_config
    from amot_mj.envs import MultiCameraEnv
    from amot_mj.envs.executor import executor_reward
    from amot_mj.evaluate import run_episode
    from amot_mj.policies import make_policy

    cfg = load_config(preset)
    env = MultiCameraEnv(cfg)
    policy = make_policy(DIAGNOSTIC[centre], env)
    reward, covered = [], []

    def on_step(env, policy, actions, infos, metrics):
        if actions is None:  # after reset
            return
        g, assigned = env.geometry, policy.assignment()  # the assignment behind this step
        for i in np.flatnonzero(assigned.any(axis=1)):
            a = assigned[i]
            reward.append(executor_reward(g.yaw[i][a], g.pitch[i][a], 0, cfg)["reward"])
            covered.append(g.covered[i][a].mean())

    vdm2c = [run_episode(env, policy, s, on_step)["vdm2c"]
             for s in seeds.split_seeds("validation", None, episodes)]
    return {"vdm2c": 100 * float(np.mean(vdm2c)), "executor_reward": float(np.mean(reward)),
            "assigned_covered": 100 * float(np.mean(covered))}


def main(argv=None) -> dict:
    a = parse(Args, argv)
    check_range("episodes", a.episodes, 1, 100_000)
    from amot_mj.config import load_config
    from amot_mj.control import CENTRES
    from amot_mj.io import atomic_write_json

    for p in a.presets:
        load_config(p)  # a bad preset fails before any work
    out = {"episodes": a.episodes, "split": "validation", "presets": {}}
    print(f"{'preset':8} {'centre':9} {'VDM2C %':>8} {'eq. 3-5 reward':>15} {'assigned covered %':>19}")
    for p in a.presets:
        out["presets"][p] = {}
        for c in CENTRES:
            r = measure(p, c, a.episodes)
            out["presets"][p][c] = r
            print(f"{p:8} {c:9} {r['vdm2c']:8.2f} {r['executor_reward']:15.4f} "
                  f"{r['assigned_covered']:19.2f}", flush=True)
    if a.out:
        atomic_write_json(a.out, out)
        print(f"wrote {a.out}")
    return out


if __name__ == "__main__":
    sys.exit(run_main(main))
