"""``--batched``: the MuJoCo Warp backend (`amot_mj.envs.warp`) against the native env, and with
``--mappo-steps`` MAPPO training on it against native MAPPO."""

from __future__ import annotations

from amot_mj.bench.subjects import bench_multi, best_times, cases
from amot_mj.config import load_config


def bench_batched(a) -> dict:
    """World steps per second of the batched backend against the native env, in one run."""
    import torch

    from amot_mj.envs.warp import BatchedMultiCameraEnv

    out = {}
    for preset in cases(a.presets, a, "batched"):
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
