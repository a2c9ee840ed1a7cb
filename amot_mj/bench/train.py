"""``--train``: every trainer's throughput in each of its configurations (the copies stepped
one by one, as one batch, in worker processes), the shares of its wall time, and whether the
learning curves agree."""

from __future__ import annotations

import time

import numpy as np

from amot_mj.bench.subjects import cases
from amot_mj.config import load_config
from amot_mj.text import plural


class _Timers:
    """Wall seconds spent inside patched callables (by label), for --train's breakdown."""

    def __init__(self):
        self.s: dict[str, float] = {}
        self._undo = []

    def wrap(self, owner, name: str, label: str) -> None:
        """Count the time inside ``owner.name`` under ``label`` until `restore`."""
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
        """Put back every wrapped attribute as it was, the last wrapped first."""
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

    from amot_mj.extras import require

    require("train", "amot-mj bench --train (it trains)")
    from stable_baselines3 import PPO
    from stable_baselines3.common.on_policy_algorithm import OnPolicyAlgorithm
    from stable_baselines3.common.vec_env.base_vec_env import VecEnv

    from amot_mj.assets import assets_dir
    from amot_mj.marl import maddpg, mappo
    from amot_mj.marl.team_envs import VecMultiCamera
    from amot_mj.train.phases import train_coordinator, train_executor

    cfg = load_config(a.train_preset, **({"episode_steps": a.train_episode_steps}
                                         if a.train_episode_steps else {}))
    sc = a.train_scale
    quiet = dict(progress=False, eval_episodes=1, eval_every=10**9, checkpoint_every=10**9)
    w = a.train_workers
    # every trainer's configurations, the first the baseline
    configs = {"one by one": {"batch": False}, "batch": {"batch": True},
               plural(w, "worker"): {"workers": w}}
    trainers = {  # name: (run(dir, **config), control steps per trainer step, kind)
        "executor PPO (k=2)": (
            lambda d, **o: train_executor(cfg, 2, d, int(16384 * sc), n_envs=8, **o, **quiet),
            1, "sb3"),
        "coordinator PPO": (
            lambda d, **o: train_coordinator(cfg, assets_dir() / "policies" / "executors", d,
                                             int(2048 * sc), n_envs=8,
                                             hyper={"row_context": True, "batch_size": 256},
                                             **o, **quiet),
            cfg.coordinator_period, "sb3"),
        "MAPPO": (lambda d, **o: mappo.train_mappo(
            cfg, d, mappo.MAPPOConfig(total_steps=int(16000 * sc)), progress=False, **o), 1,
            "mappo"),
        "MADDPG": (lambda d, **o: maddpg.train_maddpg(
            cfg, d, maddpg.MADDPGConfig(total_steps=int(16000 * sc), learning_starts=2000),
            progress=False, **o), 1, "maddpg"),
    }
    out = {}
    keep = Path(a.curves) if a.curves else None
    with tempfile.TemporaryDirectory() as tmp:
        root = keep or Path(tmp)
        for name, (train, per_step, kind) in cases(trainers.items(), a, "train"):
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
    """``text`` as a folder name: every character but letters and digits an underscore."""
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
