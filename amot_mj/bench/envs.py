"""The environment benchmarks: every env on every preset against its floor (the default mode),
the sensing variants of one preset (``--sensing``) and the copies' physics on threads
(``--threads``)."""

from __future__ import annotations

import functools

import numpy as np

from amot_mj.bench.floors import floor_batch_fn, floor_fn, visited_batch_frames, visited_frames
from amot_mj.bench.subjects import (
    COPIES,
    bench_coordinator,
    bench_executor,
    bench_multi,
    bench_vec_executor,
    bench_vec_multi,
    best_times,
    cases,
    paired_ratio,
    paired_times,
    scripted_executor_arithmetic,
)
from amot_mj.config import load_config
from amot_mj.envs import ExecutorEnv, MultiCameraEnv


def bench_envs(a) -> dict:
    """Every environment (and the batched paths) on every preset against its floor."""
    results = {"MultiCameraEnv": {}, "ExecutorEnv(k=2)": {}, "CoordinatorEnv": {}}
    for preset in cases(a.presets, a, "envs"):
        cfg = load_config(preset)
        if a.detector is not None:
            cfg = cfg.replace(detector=a.detector)
        for name, make, per_step, n in [
            ("MultiCameraEnv", bench_multi, 1, a.steps),
            ("ExecutorEnv(k=2)", bench_executor, 1, a.steps),
            ("CoordinatorEnv", bench_coordinator, cfg.coordinator_period,
             max(a.steps // cfg.coordinator_period, 1)),
        ]:
            env, run = make(cfg, n, a.repeats)
            frames = visited_frames(env, run, n)  # also the warm-up
            recon = name == "MultiCameraEnv" and cfg.detector == "projection"
            executor = scripted_executor_arithmetic(env) if name == "CoordinatorEnv" else None
            floor = floor_fn(env.sim, frames, per_step, recon, executor)
            results[name][preset] = paired_ratio(run, floor, n, a.repeats)
        for name, make in ((f"ExecutorVecEnv(k=2, {COPIES} copies)", bench_vec_executor),
                           (f"VecMultiCamera({COPIES} copies)", bench_vec_multi)):
            n = max(a.steps // COPIES, 1)
            vec, run = make(cfg, n, a.repeats)
            frames = visited_batch_frames(vec.world, run, n)
            # per copy-step, as the single environments' rows
            results.setdefault(name, {})[preset] = paired_ratio(
                run, floor_batch_fn(vec.world, frames), n, a.repeats, per_step=COPIES)
    return results


def bench_sensing(a) -> dict:
    """MultiCameraEnv on ``a.sensing`` (e.g. n6m6) against its floor, beside the same world with
    the occluders of its ``-occ`` preset and with ``detector: render``; every time is also
    divided by the plain env's and the plain floor's, all from one run (render steps are ~50x
    dearer, so it is timed on fewer steps)."""
    from amot_mj.config import OCCLUDER_PRESETS

    base = load_config(a.sensing)
    variants = {a.sensing: (base, a.steps)}
    if f"{a.sensing}-occ" in OCCLUDER_PRESETS:
        variants[f"{a.sensing}-occ"] = (load_config(f"{a.sensing}-occ"), a.steps)
    variants[f"{a.sensing} detector=render"] = (base.replace(detector="render"),
                                                max(a.steps // 50, 5))
    runs, steps = {}, {}
    for name, (cfg, n) in cases(variants.items(), a, "sensing"):
        env, run = bench_multi(cfg, n, a.repeats)
        frames = visited_frames(env, run, n)
        runs[name], steps[name] = run, n
        if name == a.sensing:
            floor = floor_fn(env.sim, frames, 1, cfg.detector == "projection")
    names = list(runs)
    times = paired_times([floor] + [runs[k] for k in names], [a.steps] + [steps[k] for k in names],
                         a.repeats)
    t_floor, per = times[0], dict(zip(names, times[1:], strict=True))
    return {name: {"steps_per_s": 1 / float(np.median(t)),
                   "ratio_to_floor": float(np.median(t / t_floor)),
                   "ratio_to_plain_env": float(np.median(t / per[a.sensing]))}
            for name, t in per.items()}


def _serial_vs_threads(sims, pool, a) -> dict:
    """Microseconds per step of ``sims``' physics serially and half on ``pool``'s thread."""
    from amot_mj.sim.world import World

    physics = World.join(sims).physics
    substeps, half = sims[0].cfg.substeps, slice(0, len(sims) // 2)
    rest = slice(len(sims) // 2, None)

    def serial(n):
        for _ in range(n):
            physics.step(substeps)

    def threaded(n):
        for _ in range(n):
            job = pool.submit(physics.step, substeps, half)
            physics.step(substeps, rest)
            job.result()
    t_serial, t_threads = best_times([serial, threaded], max(a.steps // COPIES, 1), a.repeats)
    return {"serial_us_per_step": 1e6 * t_serial, "threads_us_per_step": 1e6 * t_threads,
            "speedup": t_serial / t_threads}


def bench_threads(a) -> dict:
    """Seconds per vectorised step of the copies' physics (what `World.step` loops over):
    serially, and half in a helper thread while this one steps the other half (a one-thread
    pool: one hand-off per step). ``speedup`` > 1 would mean the threads win."""
    from concurrent.futures import ThreadPoolExecutor

    out = {}
    with ThreadPoolExecutor(1) as pool:
        for preset in cases(a.presets, a, "threads"):
            cfg = load_config(preset)
            for name, make in (("ExecutorEnv(k=2)", functools.partial(ExecutorEnv, cfg, 2)),
                               ("MultiCameraEnv", functools.partial(MultiCameraEnv, cfg))):
                envs = [make() for _ in range(COPIES)]
                for i, e in enumerate(envs):
                    e.reset(seed=i)
                out.setdefault(name, {})[preset] = _serial_vs_threads([e.sim for e in envs],
                                                                      pool, a)
    return out
