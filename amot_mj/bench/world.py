"""``--world``: one World of E worlds against E worlds stepped one by one, in one run.

Both sides do the same work each control step: the step (setpoints, target walk, waypoints,
``mj_step`` with the substeps, kinematics), the sensing and the observation encoding, for every
world. The E single worlds are E `Simulation`s (each a World of one, as every single environment
steps), the batch one `World.join` of E more; the figure is world-steps per second, and the
speed-up is the median, with its interquartile range, of the interleaved pairs' ratios. A third
row times E single `MultiCameraEnv`s (detector none) on their array fast path, the way a
vectorised trainer without the World would step them.
"""

from __future__ import annotations

import numpy as np

from amot_mj.bench.subjects import cases, paired_times
from amot_mj.config import load_config
from amot_mj.encoding import encode_rp
from amot_mj.envs import MultiCameraEnv
from amot_mj.sim.simulation import Simulation
from amot_mj.sim.world import World
from amot_mj.text import plural


def _single_worlds(cfg, E: int, actions):
    sims = [Simulation(cfg) for _ in range(E)]
    for k, s in enumerate(sims):
        s.reset(np.random.default_rng(k))

    def run(steps, pos=[0]):  # noqa: B006 - the position in the action list, kept between runs
        for _ in range(steps):
            a = actions[pos[0] % len(actions)]
            pos[0] += 1
            for k, s in enumerate(sims):
                s.step(a[k])
                encode_rp(cfg, s.observe())
    return run


def _one_world(cfg, E: int, actions):
    sims = [Simulation(cfg) for _ in range(E)]
    world = World.join(sims)
    for k, s in enumerate(sims):
        s.reset(np.random.default_rng(k))

    def run(steps, pos=[0]):  # noqa: B006
        for _ in range(steps):
            a = actions[pos[0] % len(actions)]
            pos[0] += 1
            world.step(a)
            encode_rp(cfg, world.observe())
    return run


def _single_envs(cfg, E: int, actions):
    envs = [MultiCameraEnv(cfg) for _ in range(E)]
    for k, e in enumerate(envs):
        e.reset(seed=k)

    def run(steps, pos=[0]):  # noqa: B006
        for _ in range(steps):
            a = actions[pos[0] % len(actions)]
            pos[0] += 1
            for k, e in enumerate(envs):
                if e.sim.episode_over:
                    e.reset()
                e.step_array(a[k])
    return run


def bench_world(a) -> dict:
    """World-steps per second of E single worlds, E single envs and one World of E, for every
    preset and every E of ``a.world_sizes``.

    Args:
        a: The checked ``bench`` arguments: ``presets``, ``world_sizes``, ``steps`` (world-steps
            of a timing, divided among the E worlds) and ``repeats`` (interleaved rounds).

    Returns:
        {``"World(E worlds)"``: {preset: row}}; a row holds the three steps per second, the
        World's median speed-up over the single worlds and over the single envs with their
        interquartile ranges, and ``pairs``.
    """
    out = {}
    for preset, E in cases([(p, E) for p in a.presets for E in a.world_sizes], a, "world"):
        cfg = load_config(preset, detector="none")
        actions = np.random.default_rng(0).integers(0, 9, size=(64, E, cfg.n_cameras))
        runs = [make(cfg, E, actions) for make in (_single_worlds, _single_envs, _one_world)]
        steps = max(4, a.steps // E)
        for run in runs:
            run(steps)  # warm-up
        singles, envs, world = paired_times(runs, steps, a.repeats)
        q1, med, q3 = np.percentile(singles / world, [25, 50, 75])
        q1e, mede, q3e = np.percentile(envs / world, [25, 50, 75])
        out.setdefault(f"World({plural(E, 'world')})", {})[preset] = {
            "world_steps_per_s": E / float(np.median(world)),
            "single_worlds_steps_per_s": E / float(np.median(singles)),
            "single_envs_steps_per_s": E / float(np.median(envs)),
            "speedup": float(med), "speedup_iqr": [float(q1), float(q3)],
            "speedup_over_envs": float(mede), "speedup_over_envs_iqr": [float(q1e), float(q3e)],
            "pairs": a.repeats}
    return out
