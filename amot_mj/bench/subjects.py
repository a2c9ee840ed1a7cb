"""The measured subjects of the benchmark and its timing loop.

Every ``bench_*`` here builds one environment (or one batch of copies) on a config and returns
``(env, run)``: ``run(n)`` takes ``n`` steps of fixed random actions, which `paired_ratio` times
against the subject's floor (`amot_mj.bench.floors`), in interleaved env / floor pairs.
"""

from __future__ import annotations

import time

import numpy as np

from amot_mj.envs import CoordinatorEnv, ExecutorEnv, MultiCameraEnv


def cases(items, a, what: str):
    """``items`` with a progress bar over them on stderr, one step per case measured: off with
    ``--no-progress`` (``a.progress`` False) and where stderr is not a terminal (tqdm's
    ``disable=None``), so a JSON on stdout or a log keeps no bar.

    Args:
        items: The cases, in order.
        a: The bench's arguments; one without ``progress`` shows the bar.
        what: The mode, in the bar's label (``bench envs``).

    Returns:
        An iterator over ``items``.
    """
    from tqdm.auto import tqdm

    items = list(items)
    return tqdm(items, desc=f"bench {what}", unit="case", leave=False,
                disable=None if getattr(a, "progress", True) else True)

COPIES = 8  # environment copies of the batched rows (the trainers' default)


def best_times(fns, steps: int, repeats: int) -> list[float]:
    """Seconds per step of each fn: the fastest of ``repeats`` timings, taken in alternation so
    that a noisy moment on a shared machine hits them alike.

    Args:
        fns: The timed callables, each ``fn(steps)``.
        steps: The steps of every timing.
        repeats: The timings of each fn.

    Returns:
        One float per fn: its fastest timing's seconds per step.
    """
    best = [np.inf] * len(fns)
    for _ in range(repeats):
        for k, fn in enumerate(fns):
            t0 = time.perf_counter()
            fn(steps)
            best[k] = min(best[k], time.perf_counter() - t0)
    return [b / steps for b in best]


def paired_times(fns, steps, pairs: int) -> list[np.ndarray]:
    """Seconds per step of each fn in every one of ``pairs`` rounds; within a round the fns run
    one after the other, so the k-th timings of all fns are taken side by side.

    Args:
        fns: The timed callables, each ``fn(n)`` taking ``n`` steps.
        steps: The steps of every timing, or one count per fn (a list or tuple).
        pairs: The rounds.

    Returns:
        One (pairs,) array per fn: seconds per step in each round.
    """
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
    floor, and the median steps per second of each.

    Args:
        t_env: (pairs,) the env's seconds per timed step, round by round.
        t_floor: (pairs,) the floor's, taken side by side with them.
        per_step: Steps a timed step counts for (the copies of a batch, say).

    Returns:
        ``steps_per_s`` and ``floor_steps_per_s`` (medians), ``ratio`` (the median ratio),
        ``ratio_iqr`` ([25th, 75th] percentiles) and ``pairs``.
    """
    q1, med, q3 = np.percentile(t_env / t_floor, [25, 50, 75])
    return {"steps_per_s": per_step / float(np.median(t_env)),
            "floor_steps_per_s": per_step / float(np.median(t_floor)),
            "ratio": float(med), "ratio_iqr": [float(q1), float(q3)], "pairs": len(t_env)}


def paired_ratio(env_fn, floor_fn, steps: int, pairs: int, per_step: float = 1.0) -> dict:
    """`ratio_stats` of ``pairs`` interleaved timings of ``env_fn`` and ``floor_fn``.

    Args:
        env_fn: The env's ``run(n)``.
        floor_fn: The floor's ``run(n)``.
        steps: Steps of every timing.
        pairs: Interleaved env / floor rounds.
        per_step: Steps a timed step counts for (the copies of a batch, say).

    Returns:
        The subject's row, as `ratio_stats` gives it.
    """
    return ratio_stats(*paired_times([env_fn, floor_fn], steps, pairs), per_step)


def bench_multi(cfg, steps, repeats):
    """Benchmark `MultiCameraEnv` on ``cfg``, reset with seed 0.

    Args:
        cfg: The config.
        steps: The number of fixed random joint actions drawn (seed 0).
        repeats: Unused here (the caller times the runs).

    Returns:
        ``(env, run)``: the environment, and ``run(n)`` taking ``n`` steps of the fixed random
        actions (cycled), reset when the episode ends.
    """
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
    """Benchmark `ExecutorEnv` with ``k`` targets, reset with seed 0.

    Args:
        cfg: The config.
        steps: The number of fixed random actions drawn (seed 0).
        repeats: Unused here (the caller times the runs).
        k: The number of targets, all assigned to the executor's camera.

    Returns:
        ``(env, run)``: the environment, and ``run(n)`` taking ``n`` steps of the fixed random
        actions (cycled), reset on truncation.
    """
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
    """Benchmark `CoordinatorEnv`, reset with seed 0.

    Args:
        cfg: The config.
        steps: Unused (the actions are the 64 of `coordinator_actions`).
        repeats: Unused here (the caller times the runs).

    Returns:
        ``(env, run)``: the environment, and ``run(n)`` taking ``n`` steps of the 64 fixed
        assignments of `coordinator_actions` (cycled), reset on truncation.
    """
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
    """64 fixed random assignment actions for the coordinator (seed 0), shared by the env's
    benchmark and its floor.

    Args:
        env: The `CoordinatorEnv`; its action space's ``n`` (n m) sets the width.

    Returns:
        (64, n m) int8 in {0, 1}.
    """
    return np.random.default_rng(0).integers(0, 2, size=(64, env.action_space.n)).astype(np.int8)


def scripted_executor_arithmetic(env):
    """The scripted executor's work per control step (encode the observation, act on the
    assignment the benchmark's first coordinator action makes), for CoordinatorEnv's floor.

    Args:
        env: The `CoordinatorEnv` whose executor and config it uses.

    Returns:
        ``fn(g)``: the executor's actions for the `amot_mj.sim.core.Geometry` ``g``.
    """
    from amot_mj.encoding import encode_rp

    asg = env.assignment_from_action(coordinator_actions(env)[0])
    return lambda g: env.executor.act(encode_rp(env.cfg, g), asg)


def bench_vec_executor(cfg, steps, repeats, k=2):
    """`ExecutorVecEnv` over COPIES ExecutorEnv copies (the executor trainer's env), seeded 0.

    Args:
        cfg: The config.
        steps: The number of fixed random action rows drawn (seed 0), (steps, COPIES).
        repeats: Unused here (the caller times the runs).
        k: Each copy's number of targets, all assigned to its camera.

    Returns:
        ``(vec, run)``: the vector env, and ``run(n)`` taking ``n`` batched steps of the fixed
        random actions (cycled).
    """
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
    """`VecMultiCamera` with COPIES copies (the MAPPO and MADDPG trainers' env), seed 0.

    Args:
        cfg: The config.
        steps: The number of fixed random action rows drawn (seed 0), (steps, COPIES, n).
        repeats: Unused here (the caller times the runs).

    Returns:
        ``(vec, run)``: the vector env, and ``run(n)`` taking ``n`` batched steps of the fixed
        random actions (cycled).
    """
    from amot_mj.marl.team_envs import VecMultiCamera

    vec = VecMultiCamera(cfg, COPIES, seed=0)
    vec.reset()
    acts = np.random.default_rng(0).integers(0, 9, size=(steps, COPIES, cfg.n_cameras))

    def run(n):
        for i in range(n):
            vec.step(acts[i % len(acts)])
    return vec, run
