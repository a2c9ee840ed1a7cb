"""Episodes -> metrics: run a method on MultiCameraEnv and summarise VDM2C, M2C, coverage and
the measured 3D reconstruction error (`amot_mj.reconstruction`)."""

from __future__ import annotations

import time
from pathlib import Path

import numpy as np
from tqdm.auto import tqdm

from amot_mj import seeds
from amot_mj.config import Config, load_config
from amot_mj.envs import MultiCameraEnv
from amot_mj.io import atomic_write_json
from amot_mj.metrics import REGISTRY, episode_metrics, reported, step_metrics
from amot_mj.policies import make_policy
from amot_mj.reconstruction import as_reported, summarise
from amot_mj.text import plural

METRICS = step_metrics()  # per-step means (`amot_mj.metrics.REGISTRY`), reported x100 (%)
# per-episode summaries of the reconstruction error over the episode's target-steps
# (`amot_mj.reconstruction.summarise`): RMSE and median over reconstructed target-steps
# (metres), and the share of all target-steps reconstructed within 0.5 m (reported x100, %)
RECONSTRUCTION = episode_metrics()


def run_episode(env: MultiCameraEnv, policy, seed: int, on_step=None) -> dict[str, float]:
    """Run one episode and average its metrics (the Oracle reports its own metrics).

    Args:
        env: The environment; it is reset with ``seed``.
        policy: A policy of ``env`` (`make_policy`); it is reset with ``seed``.
        seed: The episode's seed.
        on_step: Called as ``on_step(env, policy, actions, infos, metrics)`` after the reset
            (``actions`` and ``metrics`` None) and after every step; None: not called.

    Returns:
        {metric: the episode's mean of its per-step value}; with a detector, also the
            reconstruction error's summaries over the episode (`amot_mj.reconstruction.summarise`).
    """
    obs, infos = env.reset(seed=seed)
    policy.reset(seed=seed)
    if on_step is not None:
        on_step(env, policy, None, infos, None)
    sums = dict.fromkeys(METRICS, 0.0)
    steps, errs, done = 0, [], []
    while env.agents:
        actions = policy.act({a: obs[a] for a in env.agents})  # a camera that failed is gone
        obs, _, _, _, infos = env.step(actions)
        info = next(iter(infos.values()))  # the team's metrics, in every agent's info
        met = policy.step_metrics() or info
        for k in METRICS:
            sums[k] += met[k]
        if env.cfg.detector != "none":
            sensing = policy.step_sensing()  # the Oracle senses from its own (best) poses
            if sensing is None:
                err, ok = info["reconstruction_error"], info["reconstructed"]
            else:
                err, ok = as_reported(env.reconstruction_errors(*sensing))
            errs.append(err)
            done.append(ok)
        steps += 1
        if on_step is not None:
            on_step(env, policy, actions, infos, met)
    out = {k: v / steps for k, v in sums.items()}
    if errs:
        summary = summarise(np.array(errs), np.array(done))
        out.update({k: v for k, v in summary.items() if k in RECONSTRUCTION})
    return out


def evaluate(cfg: Config | str, method: str, episodes: int = 20, seed: int | None = None,
             path=None, progress: bool = True, split: str = "evaluation") -> dict:
    """Evaluate ``method`` for ``episodes`` episodes with seeds ``seed .. seed + episodes - 1``.

    The seeds must lie in the ``split``'s range.

    Args:
        cfg: A `Config` or a preset name.
        method: The method, as `make_policy` names it.
        episodes: The number of episodes.
        seed: The first episode's seed; None: the start of the split's range.
        path: Where a trained method loads from (`make_policy`); None: the shipped policy.
        progress: Show a progress bar over the episodes.
        split: ``"evaluation"`` (`amot_mj.seeds.EVALUATION`, the development evaluation split),
            ``"validation"`` (`amot_mj.seeds.VALIDATION`, for every choice made while
            developing) or ``"test"`` (`amot_mj.seeds.TEST`, read once per frozen protocol).

    Returns:
        The result: ``method``, ``preset``, ``episodes``, ``split``, ``seeds`` (first, last),
            ``episode_steps``, ``wall_s``, ``per_episode`` ({metric: one value per episode}) and,
            for every reported metric, ``{"mean", "std"}`` over the episodes (in its display unit,
            % for shares); with a detector, ``detector``.
    """
    cfg = load_config(cfg) if isinstance(cfg, str) else cfg
    seed = seeds.split_seeds(split, seed, episodes).start
    env = MultiCameraEnv(cfg)
    policy = make_policy(method, env, path=path)
    keys = reported(cfg)
    per_episode = {k: [] for k in keys}
    t0 = time.perf_counter()
    bar = tqdm(range(seed, seed + episodes), desc=f"{method} {cfg.name}", disable=not progress,
               leave=False)
    for s in bar:
        res = run_episode(env, policy, s)
        for k in keys:
            per_episode[k].append(res[k])
        bar.set_postfix(vdm2c=f"{100 * np.mean(per_episode['vdm2c']):.1f}")
    out = {"method": method, "preset": cfg.name, "episodes": episodes, "split": split,
           "seeds": [seed, seed + episodes - 1], "episode_steps": cfg.episode_steps,
           "wall_s": time.perf_counter() - t0, "policy": dict(policy.source),
           "per_episode": per_episode}
    for k in keys:
        v = np.array(per_episode[k]) * REGISTRY[k].scale
        ok = v[np.isfinite(v)]  # an episode with nothing reconstructed has no RMSE
        out[k] = {"mean": float(ok.mean()) if len(ok) else float("nan"),
                  "std": float(ok.std()) if len(ok) else float("nan")}
    if cfg.detector != "none":
        out["detector"] = {"kind": cfg.detector, "noise_px": cfg.detector_noise_px}
    return out


def format_result(r: dict) -> str:
    """One line per result: every registered metric it has, mean +- std over episodes.

    Args:
        r: A result of `evaluate`.

    Returns:
        The line, without a newline: the method, the preset, each metric in its display unit,
            the number of episodes and the wall time.
    """
    parts = []
    for k, m in REGISTRY.items():
        if k not in r:
            continue
        mean, std = r[k]["mean"], r[k]["std"]
        unit = "" if m.unit == "%" else f" {m.unit}"
        parts.append(f"{m.label} {mean:6{m.fmt}} +- {std:5{m.fmt}}{unit}")
    return (f"{r['method']:>8} {r['preset']}: " + "  ".join(parts)
            + f"  ({plural(r['episodes'], 'episode')}, {r['wall_s']:.1f} s)")


def format_policy(r: dict) -> str:
    """One line naming what the method of result ``r`` acted with: the shipped file and its
    training seed, the folder given, or a rule (`amot_mj.policies.source`).

    Args:
        r: A result of `evaluate` (its ``method`` and ``policy``).

    Returns:
        The line, without a newline.
    """
    return f"{r['method']:>8} policy: {r['policy']['text']}"


def write_json(obj, path: str | Path) -> None:
    """Atomic JSON write.

    Args:
        obj: A JSON-serialisable value (a result of `evaluate`).
        path: The file to write, indented by 2 (`amot_mj.io.atomic_write_json`).
    """
    atomic_write_json(path, obj)
