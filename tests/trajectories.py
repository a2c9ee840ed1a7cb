"""Reference trajectories: 300 control steps of every environment on every preset.

``python tests/trajectories.py`` writes ``tests/data/trajectories/<preset>.npz``; the test
(tests/test_trajectories.py) records them again with the code under test and compares every array
exactly. Each environment runs 300 control steps with episodes of 100 steps (so resets are in the
record) under seeded random actions, through its public API only: positions (joint angles,
targets), actions, observations, coverage, rewards and every numeric info.
"""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np

DATA = Path(__file__).resolve().parent / "data" / "trajectories"
STEPS, EPISODE = 300, 100
PRESETS = ("n4m5", "n4m6", "n4m7", "n6m5", "n6m6", "n4m5-occ", "n6m6-occ")
SEED = 20_261_221


def _info_arrays(out: dict, prefix: str, info: dict) -> None:
    for key, value in info.items():
        if isinstance(value, (bool, int, float, np.ndarray, np.floating, np.integer, np.bool_)):
            out.setdefault(f"{prefix}{key}", []).append(np.asarray(value))


def _positions(out: dict, prefix: str, env) -> None:
    sim = env.unwrapped.sim if hasattr(env, "unwrapped") else env.sim
    out.setdefault(f"{prefix}joints", []).append(sim.joint_angles.copy())
    out.setdefault(f"{prefix}targets", []).append(sim.target_pos.copy())


def multi_camera(cfg) -> dict:
    from amot_mj.envs import MultiCameraEnv

    env, rng, out = MultiCameraEnv(cfg), np.random.default_rng(SEED), {}
    episode = 0
    obs, infos = env.reset(seed=SEED)
    _info_arrays(out, "reset_", infos["cam0"])
    for _ in range(STEPS):
        if not env.agents:
            episode += 1
            obs, infos = env.reset(seed=SEED + episode)
            _info_arrays(out, "reset_", infos["cam0"])
        actions = {a: int(rng.integers(9)) for a in env.agents}
        obs, rewards, terms, truncs, infos = env.step(actions)
        out.setdefault("actions", []).append(np.array(list(actions.values())))
        out.setdefault("obs", []).append(np.stack([obs[a] for a in env.possible_agents]))
        out.setdefault("reward", []).append(np.array([rewards[a] for a in rewards]))
        out.setdefault("truncated", []).append(np.array([truncs[a] for a in truncs]))
        _info_arrays(out, "", infos["cam0"])
        _positions(out, "", env)
        out.setdefault("cam_xmat", []).append(env.sim.cam_xmat.copy())
    return out


def executor(cfg, k: int) -> dict:
    from amot_mj.envs import ExecutorEnv

    cfg = cfg.replace(executor_targets="mixed")
    env, rng, out = ExecutorEnv(cfg, k=k), np.random.default_rng(SEED + k), {}
    episode = 0
    obs, info = env.reset(seed=SEED)
    out.setdefault("reset_obs", []).append(obs)
    _info_arrays(out, "reset_", info)
    for t in range(STEPS):
        if t and t % EPISODE == 0:
            episode += 1
            obs, info = env.reset(seed=SEED + episode)
            out.setdefault("reset_obs", []).append(obs)
            _info_arrays(out, "reset_", info)
        a = int(rng.integers(9))
        obs, reward, term, trunc, info = env.step(a)
        out.setdefault("actions", []).append(np.array(a))
        out.setdefault("obs", []).append(obs)
        out.setdefault("reward", []).append(np.array(reward))
        out.setdefault("truncated", []).append(np.array(trunc))
        _info_arrays(out, "", info)
        _positions(out, "", env)
        out.setdefault("mount", []).append(np.array(env.sim.mounts[0]))
    return out


def coordinator(cfg) -> dict:
    from amot_mj.envs import CoordinatorEnv

    env, rng, out = CoordinatorEnv(cfg), np.random.default_rng(SEED + 100), {}
    episode, steps = 0, 0
    obs, info = env.reset(seed=SEED)
    while steps < STEPS:
        a = rng.integers(0, 2, size=env.action_space.shape)
        obs, reward, term, trunc, info = env.step(a)
        steps += len(info["period_vdm2c"])
        out.setdefault("actions", []).append(a)
        out.setdefault("obs", []).append(obs)
        out.setdefault("reward", []).append(np.array(reward))
        _info_arrays(out, "", info)
        _positions(out, "", env)
        if trunc:
            episode += 1
            obs, info = env.reset(seed=SEED + episode)
    return out


def vec_multi_camera(cfg) -> dict:
    from amot_mj.marl.team_envs import VecMultiCamera

    vec, rng, out = VecMultiCamera(cfg, 2, seed=5), np.random.default_rng(SEED + 200), {}
    obs, _ = vec.reset()
    out["reset_obs"] = [obs]
    for _ in range(STEPS):
        a = rng.integers(0, 9, size=(vec.n_envs, vec.n))
        obs, rewards, term, trunc, info = vec.step(a)  # the batched parallel API, as recorded:
        reward, done, finished = rewards[:, 0], (term | trunc).all(-1), info["episodes"]
        final_obs = info["final_obs"]
        for key, value in (("actions", a), ("obs", obs), ("reward", reward),
                           ("done", done), ("final_obs", final_obs),
                           ("finished", np.array(finished, dtype=np.float64).reshape(-1, 2))):
            out.setdefault(key, []).append(value)
    out["finished"] = [np.concatenate(out["finished"])]
    return out


def sb3_vec(cfg, kind: str) -> dict:
    from amot_mj.envs import CoordinatorEnv, ExecutorEnv
    from amot_mj.train.sb3_envs import CoordinatorVecEnv, ExecutorVecEnv

    if kind == "executor":
        vec = ExecutorVecEnv([lambda: ExecutorEnv(cfg, k=2)] * 2)
    else:
        vec = CoordinatorVecEnv([lambda: CoordinatorEnv(cfg)] * 2)
    vec.seed(SEED)
    rng, out = np.random.default_rng(SEED + 300), {}
    out["reset_obs"] = [vec.reset()]
    steps = 0
    while steps < STEPS:
        if kind == "executor":
            a = rng.integers(0, 9, size=2)
        else:
            a = rng.integers(0, 2, size=(2,) + vec.action_space.shape)
        obs, reward, done, infos = vec.step(a)
        steps += 1 if kind == "executor" else len(infos[0]["period_vdm2c"])
        for key, value in (("actions", a), ("obs", obs), ("reward", reward), ("done", done)):
            out.setdefault(key, []).append(value)
        for i, info in enumerate(infos):
            info = dict(info)
            term = info.pop("terminal_observation", None)
            if term is not None:
                out.setdefault(f"terminal_obs{i}", []).append(term)
            _info_arrays(out, f"env{i}_", info)
    return out


def record(preset: str) -> dict[str, np.ndarray]:
    """Every environment's trajectory on ``preset``, as flat ``{env/key: array}``."""
    from amot_mj.config import load_config

    cfg = load_config(preset, episode_steps=EPISODE)
    parts = {"multi_camera": multi_camera(cfg), "executor_k1": executor(cfg, 1),
             "executor_k3": executor(cfg, 3), "coordinator": coordinator(cfg),
             "vec_multi_camera": vec_multi_camera(cfg), "vec_executor": sb3_vec(cfg, "executor"),
             "vec_coordinator": sb3_vec(cfg, "coordinator")}
    out = {f"{env}/{key}": np.stack(values) for env, d in parts.items()
           for key, values in d.items()}
    return {k: v.astype(np.int8) if k.endswith("/actions") else v for k, v in out.items()}


def main(argv: list[str]) -> None:
    DATA.mkdir(parents=True, exist_ok=True)
    for preset in argv or PRESETS:
        arrays = record(preset)
        np.savez_compressed(DATA / f"{preset}.npz", **arrays)
        print(f"{preset}: {len(arrays)} arrays, {sum(a.nbytes for a in arrays.values())} bytes")


if __name__ == "__main__":
    main(sys.argv[1:])
