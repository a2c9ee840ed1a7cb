"""Environment steps per second against a floor measured in the same run.

The floor of an environment is a bare loop over the same MuJoCo model: ``mj_step`` with the same
substeps plus the sensing of the states the env visits (recorded in a first pass that is also the
warm-up): the geometry call (`amot_mj.sim.simulation.observe_state`) and, for
MultiCameraEnv with a detector (``--detector``, default the preset's ``projection``), the
reconstruction of every target from its detections (`amot_mj.reconstruction.measure`), which the
environment reports each step. ``ratio`` is the env's time per step divided by the floor's (1.0 =
no overhead). CoordinatorEnv's step runs ``coordinator_period`` control steps with the scripted
executor, so its floor does too, and counts the executor's own arithmetic (its observation
encoding and action choice). The batched rows (`ExecutorVecEnv`, `VecMultiCamera`: 8 copies
stepped by `amot_mj.sim.batch.SimBatch`) are timed per copy-step against a batched floor:
``mj_step`` for every copy, then one batched sensing call on the states the batch visited.

Other modes: ``--train`` (each trainer's throughput, configurations side by side, with its
learning curves), ``--threads`` (the copies' physics serially and over two threads),
``--sensing`` (occluders and the render detector) and ``--batched`` (MuJoCo Warp). The
benchmark tables of the README and the docs are written from the committed results/bench*.json
by ``scripts/docs_tables.py``.
"""

from __future__ import annotations

import functools
import json
import sys
import time
from dataclasses import dataclass

import numpy as np

from amot_mj.cli import arg, parse, run_main
from amot_mj.config import PRESETS, load_config
from amot_mj.envs import CoordinatorEnv, ExecutorEnv, MultiCameraEnv
from amot_mj.sim.simulation import observe_state


@dataclass
class Args:
    """Benchmark env steps/s against the bare mj_step + geometry floor."""

    presets: list[str] = arg(default_factory=lambda: list(PRESETS), help="presets to measure")
    steps: int = arg(2000, "steps per timing (coordinator: steps // period)")
    repeats: int = arg(5, "timings per measurement, env and floor alternating; the fastest is kept")
    json: bool = arg(False, "print one JSON object instead of a table")
    detector: str | None = arg(None, "MultiCameraEnv's detector: projection, render or none "
                               "(default: the preset's)")
    batched: bool = arg(False, "measure BatchedMultiCameraEnv (MuJoCo Warp) env steps/s against "
                        "--num-worlds, beside the native MultiCameraEnv (needs the [gpu] extra)")
    num_worlds: list[int] = arg(default_factory=lambda: [1, 64, 1024],
                                help="world counts for --batched")
    device: str = arg("cpu", "device for --batched: cpu or cuda")
    sensing: str | None = arg(None, "measure the sensing variants of this preset in one run: "
                              "MultiCameraEnv as it is, with its -occ occluders, and with "
                              "detector: render, each against the preset's own floor")
    threads: bool = arg(False, "time the physics of COPIES copies (mj_step with the substeps, "
                        "kinematics) per vectorised step, serially and split over two threads "
                        "(MuJoCo releases the GIL), on --presets")
    train: bool = arg(False, "time every trainer (executor and coordinator PPO, MAPPO, MADDPG) "
                      "with its copies stepped one by one, as one batch (where it has one) and "
                      "in --train-workers processes: steps/s, the shares of env stepping, "
                      "inference and updates, and whether the learning curves agree")
    train_workers: int = arg(2, "worker processes for --train's workers configuration")
    train_preset: str = arg("n4m5", "--train's preset (the coordinator runs over the shipped "
                            "K = 3 executors)")
    train_episode_steps: int | None = arg(None, "--train's episode length (default: the "
                                          "preset's)")
    curves: str | None = arg(None, "with --train: keep the runs under this folder and draw "
                             "their learning curves over each other in <folder>/curves.png")
    train_scale: float = arg(1.0, "--train's run lengths x this (1: about 10-30 s per run)")
    mappo_steps: int = arg(0, "with --batched: also time this many MAPPO training steps on the "
                           "warp backend at each --num-worlds, beside native MAPPO (8 copies)")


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


def visited_frames(env, run, steps: int) -> list:
    """(cam_xpos, cam_xmat, target_pos) after every physics step of ``steps`` env steps: the
    states the env visits, for its floor to sense (so the floor's sensing, whose cost depends on
    what is covered, works on the env's own states rather than on one frozen pose)."""
    sim, frames = env.sim, []
    step = sim.step

    def recording(actions):
        out = step(actions)
        frames.append((sim.cam_xpos.copy(), sim.cam_xmat.copy(), sim.target_pos.copy()))
        return out
    sim.step = recording
    try:
        run(steps)
    finally:
        del sim.step
    return frames


def floor_fn(sim, frames, per_step: int = 1, reconstruct: bool = False, executor=None):
    """The bare loop: ``mj_step`` with the env's substeps, then the sensing core (and the
    reconstruction) on the next of the env's visited ``frames``; ``executor(observation)``, where
    given, is the executor's own arithmetic (CoordinatorEnv's floor counts it)."""
    import mujoco  # after amot_mj, which picks the headless GL backend

    from amot_mj import reconstruction

    m, d, cfg = sim.model, sim.data, sim.cfg
    rng = np.random.default_rng(0)
    pos_k = [0]

    def run(steps):
        k = pos_k[0]
        for _ in range(steps):
            for _ in range(per_step):
                mujoco.mj_step(m, d, nstep=cfg.substeps)
                xpos, xmat, pos = frames[k % len(frames)]
                k += 1
                g = observe_state(cfg, xpos, xmat, pos, sim.line_of_sight(pos, xpos))
                if reconstruct:
                    reconstruction.measure(cfg, xpos, xmat, pos, g.covered, rng)
                if executor is not None:
                    executor(g)
        pos_k[0] = k
    return run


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


COPIES = 8  # environment copies of the batched rows (the trainers' default)


def bench_vec_executor(cfg, steps, repeats, k=2):
    """`ExecutorVecEnv` over COPIES ExecutorEnv copies (the executor trainer's env)."""
    from amot_mj.train.vec_batched import ExecutorVecEnv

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
    from amot_mj.marl.vec import VecMultiCamera

    vec = VecMultiCamera(cfg, COPIES, seed=0)
    vec.reset()
    acts = np.random.default_rng(0).integers(0, 9, size=(steps, COPIES, cfg.n_cameras))

    def run(n):
        for i in range(n):
            vec.step(acts[i % len(acts)])
    return vec, run


def visited_batch_frames(batch, run, steps: int) -> list:
    """`visited_frames` for a `SimBatch`: the stacked frames every batched step senses."""
    frames, observe = [], batch.observe

    def recording():
        out = observe()
        frames.append((batch._xpos.copy(), batch._xmat.copy(), batch._pos.copy()))
        return out
    batch.observe = recording
    try:
        run(steps)
    finally:
        del batch.observe
    return frames


def floor_batch_fn(batch, frames):
    """The batched rows' floor: ``mj_step`` with the substeps for every copy, then one batched
    call of the sensing core on the next of the visited ``frames`` (occluders: each copy's rays)."""
    import mujoco

    from amot_mj.sim.simulation import line_of_sight

    sims, cfg = batch.sims, batch.cfg
    pos_k = [0]

    def run(steps):
        k = pos_k[0]
        for _ in range(steps):
            for s in sims:
                mujoco.mj_step(s.model, s.data, nstep=cfg.substeps)
            xpos, xmat, pos = frames[k % len(frames)]
            k += 1
            visible = None
            if batch._occluded:
                visible = np.stack([line_of_sight(s.model, s.data, xpos[i], pos[i])
                                    for i, s in enumerate(sims)])
            observe_state(cfg, xpos, xmat, pos, visible)
        pos_k[0] = k
    return run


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


def scripted_executor_arithmetic(env):
    """The scripted executor's work per control step (encode the observation, act on the
    assignment the benchmark's first coordinator action makes), for CoordinatorEnv's floor."""
    from amot_mj.encoding import encode_rp

    asg = env.assignment_from_action(coordinator_actions(env)[0])
    return lambda g: env.executor.act(encode_rp(env.cfg, g), asg)


def coordinator_actions(env) -> np.ndarray:  # one definition for the env and its floor
    """64 fixed random assignment actions (64, n m) int8 in {0, 1} for ``env``'s coordinator action
    space (seed 0), shared by the env's benchmark and its floor."""
    return np.random.default_rng(0).integers(0, 2, size=(64, env.action_space.n)).astype(np.int8)


def bench_batched(a) -> dict:
    """World steps per second of the batched backend against the native env, in one run."""
    import torch

    from amot_mj.batched import BatchedMultiCameraEnv

    out = {}
    for preset in a.presets:
        cfg = load_config(preset, detector="none")
        env, run = bench_multi(cfg, a.steps, a.repeats)
        run(min(a.steps, 50))
        native = 1 / best_times([run], a.steps, a.repeats)[0]
        rows = {"native_steps_per_s": native}
        for nw in a.num_worlds:
            batch = BatchedMultiCameraEnv(cfg, nw, a.device)
            batch.reset(seed=0)
            acts = torch.randint(0, 9, (nw, cfg.n_cameras), generator=torch.Generator().manual_seed(0))
            acts = acts.to(batch.torch_device)
            batch.step(acts)  # compile / warm up
            steps = max(3, min(a.steps, 200_000 // nw))

            def go(k, batch=batch, acts=acts):
                for _ in range(k):
                    batch.step(acts)
            t = best_times([go], steps, max(1, min(a.repeats, 3)))[0]
            rows[str(nw)] = {"world_steps_per_s": nw / t, "ratio_to_native": nw / t / native}
        if a.mappo_steps:
            rows["mappo"] = bench_mappo(cfg, a)
        out[preset] = rows
    return out


def bench_mappo(cfg, a) -> dict:
    """MAPPO training steps/s (rollouts and updates, one short run each): native (8 copies)
    and the warp backend at each --num-worlds (rollout 100 steps per world, as the default)."""
    import tempfile
    from pathlib import Path

    from amot_mj.marl.mappo import MAPPOConfig, train_mappo

    def rate(backend, n_envs):
        hp = MAPPOConfig(total_steps=max(a.mappo_steps, 2 * 100 * n_envs), n_envs=n_envs)
        with tempfile.TemporaryDirectory() as d:
            r = train_mappo(cfg, Path(d) / "run", hp, progress=False, backend=backend,
                            device=a.device if backend == "warp" else "cpu")
        return r["steps_per_s"]

    native = rate("native", 8)
    rows = {"native_steps_per_s": native}
    for nw in a.num_worlds:
        sps = rate("warp", nw)
        rows[str(nw)] = {"train_steps_per_s": sps, "ratio_to_native": sps / native}
    return rows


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
    for name, (cfg, n) in variants.items():
        env, run = bench_multi(cfg, n, a.repeats)
        frames = visited_frames(env, run, n)
        runs[name], steps[name] = run, n
        if name == a.sensing:
            floor = floor_fn(env.sim, frames, 1, cfg.detector == "projection")
    per = {}
    per[a.sensing], t_floor = best_times([runs[a.sensing], floor], a.steps, a.repeats)
    for name in list(runs)[1:]:
        per[name] = best_times([runs[name]], steps[name], a.repeats)[0]
    return {name: {"steps_per_s": 1 / t, "ratio_to_floor": t / t_floor,
                   "ratio_to_plain_env": t / per[a.sensing]} for name, t in per.items()}


def _serial_vs_threads(sims, pool, a) -> dict:
    from amot_mj.sim.batch import step_physics as _physics

    half = len(sims) // 2

    def serial(n):
        for _ in range(n):
            _physics(sims)

    def threaded(n):
        for _ in range(n):
            job = pool.submit(_physics, sims[:half])
            _physics(sims[half:])
            job.result()
    t_serial, t_threads = best_times([serial, threaded], max(a.steps // COPIES, 1), a.repeats)
    return {"serial_us_per_step": 1e6 * t_serial, "threads_us_per_step": 1e6 * t_threads,
            "speedup": t_serial / t_threads}


def bench_threads(a) -> dict:
    """Seconds per vectorised step of the copies' physics (what `SimBatch.step` loops over):
    serially, and half in a helper thread while this one steps the other half (a one-thread
    pool: one hand-off per step). ``speedup`` > 1 would mean the threads win."""
    from concurrent.futures import ThreadPoolExecutor

    out = {}
    with ThreadPoolExecutor(1) as pool:
        for preset in a.presets:
            cfg = load_config(preset)
            for name, make in (("ExecutorEnv(k=2)", functools.partial(ExecutorEnv, cfg, 2)),
                               ("MultiCameraEnv", functools.partial(MultiCameraEnv, cfg))):
                envs = [make() for _ in range(COPIES)]
                for i, e in enumerate(envs):
                    e.reset(seed=i)
                out.setdefault(name, {})[preset] = _serial_vs_threads([e.sim for e in envs],
                                                                      pool, a)
    return out


class _Timers:
    """Wall seconds spent inside patched callables (by label), for --train's breakdown."""

    def __init__(self):
        self.s: dict[str, float] = {}
        self._undo = []

    def wrap(self, owner, name: str, label: str) -> None:
        f = getattr(owner, name)
        own = name in vars(owner)  # an inherited attribute is deleted again, not copied down

        def timed(*args, **kw):
            t0 = time.perf_counter()
            try:
                return f(*args, **kw)
            finally:
                self.s[label] = self.s.get(label, 0.0) + time.perf_counter() - t0
        setattr(owner, name, timed)
        self._undo.append((owner, name, f, own))

    def restore(self) -> None:
        for owner, name, f, own in reversed(self._undo):
            if own:
                setattr(owner, name, f)
            else:
                delattr(owner, name)
        self._undo.clear()


def bench_train(a) -> dict:
    """Each trainer for a short run in each of its configurations: the copies stepped one by
    one in this process (the baseline), as one batch in this process (``batch``, where the
    trainer has it) and in ``--train-workers`` processes. Per configuration: steps/s
    (environment control steps), the shares of wall time in env stepping (the trainer's wait
    for its copies), inference (the rest of rollout collection) and updates, the speed-up
    against the baseline measured in the same run, and whether its learning curve (the
    progress.csv episode rewards) equals the baseline's."""
    import shutil
    import tempfile
    from pathlib import Path

    from stable_baselines3 import PPO
    from stable_baselines3.common.on_policy_algorithm import OnPolicyAlgorithm
    from stable_baselines3.common.vec_env.base_vec_env import VecEnv

    from amot_mj.assets import assets_dir
    from amot_mj.marl import maddpg, mappo
    from amot_mj.marl.vec import VecMultiCamera
    from amot_mj.train.phases import train_coordinator, train_executor

    cfg = load_config(a.train_preset, **({"episode_steps": a.train_episode_steps}
                                         if a.train_episode_steps else {}))
    sc = a.train_scale
    quiet = dict(progress=False, eval_episodes=1, eval_every=10**9, checkpoint_every=10**9)
    w = a.train_workers
    trainers = {  # name: (run(dir, **config), control steps per trainer step, kind, configs)
        "executor PPO (k=2)": (
            lambda d, **o: train_executor(cfg, 2, d, int(16384 * sc), n_envs=8, **o, **quiet),
            1, "sb3", {"one by one": {"batch": False}, "batch": {"batch": True},
                       f"{w} workers": {"workers": w}}),
        "coordinator PPO": (
            lambda d, **o: train_coordinator(cfg, assets_dir() / "policies" / "executors", d,
                                             int(2048 * sc), n_envs=8,
                                             hyper={"row_context": True, "batch_size": 256},
                                             **o, **quiet),
            cfg.coordinator_period, "sb3", {"one by one": {"batch": False},
                                            "batch": {"batch": True},
                                            f"{w} workers": {"workers": w}}),
        "MAPPO": (lambda d, **o: mappo.train_mappo(
            cfg, d, mappo.MAPPOConfig(total_steps=int(16000 * sc)), progress=False, **o), 1,
            "mappo", {"one by one": {"batch": False}, "batch": {"batch": True},
                      f"{w} workers": {"workers": w}}),
        "MADDPG": (lambda d, **o: maddpg.train_maddpg(
            cfg, d, maddpg.MADDPGConfig(total_steps=int(16000 * sc), learning_starts=2000),
            progress=False, **o), 1, "maddpg",
            {"one by one": {"batch": False}, "batch": {"batch": True},
             f"{w} workers": {"workers": w}}),
    }
    out = {}
    keep = Path(a.curves) if a.curves else None
    with tempfile.TemporaryDirectory() as tmp:
        root = keep or Path(tmp)
        for name, (train, per_step, kind, configs) in trainers.items():
            rows, curves = {}, {}
            for label, opts in configs.items():
                tm = _Timers()
                if kind == "sb3":
                    tm.wrap(VecEnv, "step", "env")
                    tm.wrap(OnPolicyAlgorithm, "collect_rollouts", "rollout")
                    tm.wrap(PPO, "train", "updates")
                else:
                    tm.wrap(VecMultiCamera, "step", "env")  # ShardedVecMultiCamera's too
                    if kind == "mappo":
                        tm.wrap(mappo, "_rollout_native", "rollout")
                        tm.wrap(mappo, "_ppo_update", "updates")
                    else:
                        tm.wrap(maddpg, "_update", "updates")
                run_dir = root / _slug(name) / _slug(label)
                if run_dir.exists():  # a --curves folder of an earlier benchmark
                    shutil.rmtree(run_dir)
                try:
                    res = train(run_dir, **opts)
                finally:
                    tm.restore()
                curves[label] = _curve(run_dir)
                # the trainer's own clock: learning only (not start-up, imports or worker spawns)
                wall = res["new_steps"] / res["steps_per_s"]
                steps = res["new_steps"] * per_step
                env, upd = tm.s.get("env", 0.0), tm.s.get("updates", 0.0)
                infer = (tm.s["rollout"] - env) if "rollout" in tm.s else max(wall - env - upd, 0.0)
                rows[label] = {"steps_per_s": steps / wall, "wall_s": wall,
                               "env_share": env / wall, "inference_share": infer / wall,
                               "updates_share": upd / wall}
            base_label = next(iter(configs))
            base = rows[base_label]["steps_per_s"]
            for label, r in rows.items():
                r["speedup"] = r["steps_per_s"] / base
                r["episodes"] = len(curves[label])
                r["same_curve"] = curves[label] == curves[base_label]
            out[name] = rows
    if keep is not None:
        plot_curves(keep, out)
    return out


def _slug(text: str) -> str:
    return "".join(c if c.isalnum() else "_" for c in text).strip("_").lower()


def _curve(run_dir) -> list[tuple[float, float]]:
    """(env_steps, episode_reward) of every episode in a run's progress.csv."""
    import csv

    with open(run_dir / "progress.csv", newline="") as f:
        return [(float(r["env_steps"]), float(r["episode_reward"])) for r in csv.DictReader(f)]


def plot_curves(root, res: dict) -> None:
    """``root``/curves.png: each trainer's learning curves (episode reward against control
    steps), one line per configuration, drawn over each other."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(1, len(res), figsize=(4.2 * len(res), 3.4))
    styles = [dict(lw=3.0, alpha=0.45), dict(lw=1.4, ls="--"), dict(lw=1.0, ls=":", c="k")]
    for ax, (name, rows) in zip(np.atleast_1d(axes), res.items(), strict=True):
        for (label, r), style in zip(rows.items(), styles, strict=False):
            pts = np.array(_curve(root / _slug(name) / _slug(label))).reshape(-1, 2)
            x = np.unique(pts[:, 0])  # the mean reward of the episodes that end at each step
            y = [pts[pts[:, 0] == v, 1].mean() for v in x]
            ax.plot(x, y, label=f"{label}: {r['steps_per_s']:.0f} steps/s", **style)
        ax.set_title(name)
        ax.set_xlabel("environment control steps")
        ax.legend(fontsize=7)
    np.atleast_1d(axes)[0].set_ylabel("episode reward")
    fig.tight_layout()
    fig.savefig(root / "curves.png", dpi=110)
    plt.close(fig)


def bench_envs(a) -> dict:
    """Every environment (and the batched paths) on every preset against its floor."""
    results = {"MultiCameraEnv": {}, "ExecutorEnv(k=2)": {}, "CoordinatorEnv": {}}
    for preset in a.presets:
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
            t_env, t_floor = best_times([run, floor], n, a.repeats)
            results[name][preset] = {"steps_per_s": 1 / t_env, "floor_steps_per_s": 1 / t_floor,
                                     "ratio": t_env / t_floor}
        for name, make in ((f"ExecutorVecEnv(k=2, {COPIES} copies)", bench_vec_executor),
                           (f"VecMultiCamera({COPIES} copies)", bench_vec_multi)):
            n = max(a.steps // COPIES, 1)
            vec, run = make(cfg, n, a.repeats)
            frames = visited_batch_frames(vec.batch, run, n)
            t_env, t_floor = best_times([run, floor_batch_fn(vec.batch, frames)], n, a.repeats)
            # per copy-step, as the single environments' rows
            results.setdefault(name, {})[preset] = {
                "steps_per_s": COPIES / t_env, "floor_steps_per_s": COPIES / t_floor,
                "ratio": t_env / t_floor}
    return results


def show_envs(res: dict, a) -> None:
    """Print the environment benchmark ``res`` (env and floor steps per second, their ratio) as a
    table; ``a`` are the command's arguments."""
    print(f"{'environment':<30} {'preset':<8} {'env steps/s':>12} {'floor steps/s':>14} "
          f"{'ratio':>6}")
    for name, rows in res.items():
        for preset, r in rows.items():
            print(f"{name:<30} {preset:<8} {r['steps_per_s']:12.0f} "
                  f"{r['floor_steps_per_s']:14.0f} {r['ratio']:6.2f}")


def show_train(res: dict, a) -> None:
    """Print the training benchmark ``res`` (steps per second, speed-up, time shares of env,
    inference and updates, whether the learning curve is the same) as a table."""
    print(f"{'trainer':<20} {'copies stepped':<14} {'steps/s':>9} {'speed-up':>9} "
          f"{'env':>6} {'infer':>6} {'update':>7} {'same curve':>11}")
    for name, rows in res.items():
        for label, r in rows.items():
            print(f"{name:<20} {label:<14} {r['steps_per_s']:9.0f} {r['speedup']:9.2f} "
                  f"{r['env_share']:6.0%} {r['inference_share']:6.0%} "
                  f"{r['updates_share']:7.0%} {str(r['same_curve']):>11}")


def show_threads(res: dict, a) -> None:
    """Print the physics-threads benchmark ``res`` (microseconds per step serial and on 2 threads,
    speed-up) as a table."""
    print(f"{'physics of ' + str(COPIES) + ' copies':<22} {'preset':<8} {'serial us':>10} "
          f"{'2 threads us':>13} {'speed-up':>9}")
    for name, rows in res.items():
        for preset, r in rows.items():
            print(f"{name:<22} {preset:<8} {r['serial_us_per_step']:10.0f} "
                  f"{r['threads_us_per_step']:13.0f} {r['speedup']:9.2f}")


def show_sensing(res: dict, a) -> None:
    """Print the sensing benchmark ``res`` (steps per second and ratios to the floor and to the
    plain env) as a table."""
    print(f"{'MultiCameraEnv':<24} {'steps/s':>9} {'/ floor':>8} {'/ plain env':>12}")
    for name, r in res.items():
        print(f"{name:<24} {r['steps_per_s']:9.0f} {r['ratio_to_floor']:8.2f} "
              f"{r['ratio_to_plain_env']:12.2f}")


def show_batched(res: dict, a) -> None:
    """Print the batched-env benchmark ``res`` per preset and number of worlds (``a.num_worlds``):
    world steps per second against the native env, and MAPPO training steps per second where
    measured."""
    print(f"{'preset':<6} {'worlds':>7} {'world steps/s':>14} {'native steps/s':>15} {'ratio':>7}")
    for preset, rows in res.items():
        for nw in a.num_worlds:
            r = rows[str(nw)]
            print(f"{preset:<6} {nw:7d} {r['world_steps_per_s']:14.0f} "
                  f"{rows['native_steps_per_s']:15.0f} {r['ratio_to_native']:7.2f}")
        if "mappo" in rows:
            mp = rows["mappo"]
            for nw in a.num_worlds:
                print(f"{preset:<6} {nw:7d} MAPPO training steps/s "
                      f"{mp[str(nw)]['train_steps_per_s']:.0f} (native MAPPO "
                      f"{mp['native_steps_per_s']:.0f}, ratio {mp[str(nw)]['ratio_to_native']:.2f})")


def check_args(a) -> None:
    """Every argument in range before anything is timed (one line, exit 2 otherwise)."""
    from amot_mj.batched import MAX_WORLDS
    from amot_mj.cli import check_device, check_range
    from amot_mj.errors import UsageError

    check_range("steps", a.steps, 1, 10 ** 8)
    check_range("repeats", a.repeats, 1, 1000)
    for nw in a.num_worlds:
        check_range("num_worlds", nw, 1, MAX_WORLDS)
    check_device("device", a.device)
    check_range("train_workers", a.train_workers, 1, 64)
    check_range("mappo_steps", a.mappo_steps, 0, 10 ** 8)
    if a.train_episode_steps is not None:
        check_range("train_episode_steps", a.train_episode_steps, 1, 1_000_000)
    if not 0.0 < a.train_scale <= 1000.0:
        raise UsageError(f"--train-scale {a.train_scale} must be in (0, 1000]")
    from amot_mj.config import OCCLUDER_PRESETS

    for p in a.presets + ([a.sensing] if a.sensing else []):
        if p not in PRESETS + OCCLUDER_PRESETS:
            load_config(p)  # a YAML path, or the error naming the presets
    if a.detector not in (None, "projection", "render", "none"):
        raise UsageError(f"--detector {a.detector!r} is not projection, render or none")


def main(argv=None):
    """Run ``amot-mj bench`` with ``argv`` (default: the command line)."""
    a = parse(Args, argv)
    check_args(a)
    for on, run, show in ((a.train, bench_train, show_train),
                          (a.threads, bench_threads, show_threads),
                          (a.sensing, bench_sensing, show_sensing),
                          (a.batched, bench_batched, show_batched),
                          (True, bench_envs, show_envs)):
        if on:
            res = run(a)
            if a.json:
                print(json.dumps(res, indent=2))
            else:
                show(res, a)
            return res
    return None


if __name__ == "__main__":
    sys.exit(run_main(main))
