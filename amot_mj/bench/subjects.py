"""The measured subjects of the benchmark and its timing loop.

Every ``bench_*`` here builds one environment (or one batch of copies) on a config and returns
``(env, run)``: ``run(n)`` takes ``n`` steps of fixed random actions, which `paired_ratio` times
against the subject's floor (`amot_mj.bench.floors`), in interleaved env / floor pairs.
"""

from __future__ import annotations

import time

import numpy as np

from amot_mj.envs import CoordinatorEnv, ExecutorEnv, MultiCameraEnv

COPIES = 8  # environment copies of the batched rows (the trainers' default)


def best_times(fns, steps: int, repeats: int) -> list[float]:
    """Seconds per step of each fn: the fastest of ``repeats`` timings, taken in alternation so
    that a noisy moment on a shared machine hits them alike."""
    best = [np.inf] * len(fns)
    for _ in range(repeats):
        for k, fn in enumerate(fns):
            t0 = time.perf_counter()
            fn(steps)
            best[k] = min(best[k], time.perf_counter() - t0)
    return [b / steps for b in best]


def paired_times(fns, steps, pairs: int) -> list[np.ndarray]:
    """Seconds per step of each fn in every one of ``pairs`` rounds; within a round the fns run
    one after the other, so the k-th timings of all fns are taken side by side. ``steps``: the
    steps of every timing, or one count per fn."""
    counts = list(steps) if isinstance(steps, (list, tuple)) else [steps] * len(fns)
    times = np.empty((len(fns), pairs))
    for p in range(pairs):
        for k, (fn, n) in enumerate(zip(fns, counts, strict=True)):
            t0 = time.perf_counter()
            fn(n)
            times[k, p] = (time.perf_counter() - t0) / n
    return list(times)


def ratio_stats(t_env: np.ndarray, t_floor: np.ndarray, per_step: float = 1.0) -> dict:
    """The row of one subject: the median and interquartile range of the per-pair ratios env /
    floor, and the median steps per second of each (``per_step`` steps a timed step)."""
    q1, med, q3 = np.percentile(t_env / t_floor, [25, 50, 75])
    return {"steps_per_s": per_step / float(np.median(t_env)),
            "floor_steps_per_s": per_step / float(np.median(t_floor)),
            "ratio": float(med), "ratio_iqr": [float(q1), float(q3)], "pairs": len(t_env)}


def paired_ratio(env_fn, floor_fn, steps: int, pairs: int, per_step: float = 1.0) -> dict:
    """`ratio_stats` of ``pairs`` interleaved timings of ``env_fn`` and ``floor_fn``."""
    return ratio_stats(*paired_times([env_fn, floor_fn], steps, pairs), per_step)


def bench_multi(cfg, steps, repeats):
    """Benchmark `MultiCameraEnv` on ``cfg``: returns ``(env, run)``, ``run(n)`` taking ``n`` steps
    of fixed random joint actions (reset when the episode ends). ``repeats`` is unused here (the
    caller times the runs)."""
    env = MultiCameraEnv(cfg)
    env.reset(seed=0)
    rng = np.random.default_rng(0)
    acts = [{a: int(x) for a, x in zip(env.possible_agents, row, strict=True)}
            for row in rng.integers(0, 9, size=(steps, len(env.possible_agents)))]

    def run(n):
        for i in range(n):
            if not env.agents:
                env.reset()
            env.step(acts[i % len(acts)])
    return env, run


def bench_executor(cfg, steps, repeats, k=2):
    """Benchmark `ExecutorEnv` with ``k`` targets: returns ``(env, run)``, ``run(n)`` taking ``n``
    steps of fixed random actions (reset on truncation). ``repeats`` is unused here."""
    env = ExecutorEnv(cfg, k)
    env.reset(seed=0)
    acts = np.random.default_rng(0).integers(0, 9, size=steps).tolist()

    def run(n):
        for i in range(n):
            *_, trunc, _ = env.step(acts[i % len(acts)])
            if trunc:
                env.reset()
    return env, run


def bench_coordinator(cfg, steps, repeats):
    """Benchmark `CoordinatorEnv`: returns ``(env, run)``, ``run(n)`` taking ``n`` steps of the 64
    fixed assignments of `coordinator_actions` (reset on truncation). ``repeats`` is unused here."""
    env = CoordinatorEnv(cfg)
    env.reset(seed=0)
    acts = coordinator_actions(env)

    def run(n):
        for i in range(n):
            *_, trunc, _ = env.step(acts[i % 64])
            if trunc:
                env.reset()
    return env, run


def coordinator_actions(env) -> np.ndarray:  # one definition for the env and its floor
    """64 fixed random assignment actions (64, n m) int8 in {0, 1} for ``env``'s coordinator action
    space (seed 0), shared by the env's benchmark and its floor."""
    return np.random.default_rng(0).integers(0, 2, size=(64, env.action_space.n)).astype(np.int8)


def scripted_executor_arithmetic(env):
    """The scripted executor's work per control step (encode the observation, act on the
    assignment the benchmark's first coordinator action makes), for CoordinatorEnv's floor."""
    from amot_mj.encoding import encode_rp

    asg = env.assignment_from_action(coordinator_actions(env)[0])
    return lambda g: env.executor.act(encode_rp(env.cfg, g), asg)


def bench_vec_executor(cfg, steps, repeats, k=2):
    """`ExecutorVecEnv` over COPIES ExecutorEnv copies (the executor trainer's env)."""
    from amot_mj.train.sb3_envs import ExecutorVecEnv

    vec = ExecutorVecEnv([lambda: ExecutorEnv(cfg, k)] * COPIES)
    vec.seed(0)
    vec.reset()
    acts = np.random.default_rng(0).integers(0, 9, size=(steps, COPIES))

    def run(n):
        for i in range(n):
            vec.step(acts[i % len(acts)])
    return vec, run


def bench_vec_multi(cfg, steps, repeats):
    """`VecMultiCamera` with COPIES copies (the MAPPO and MADDPG trainers' env)."""
    from amot_mj.marl.team_envs import VecMultiCamera

    vec = VecMultiCamera(cfg, COPIES, seed=0)
    vec.reset()
    acts = np.random.default_rng(0).integers(0, 9, size=(steps, COPIES, cfg.n_cameras))

    def run(n):
        for i in range(n):
            vec.step(acts[i % len(acts)])
    return vec, run
