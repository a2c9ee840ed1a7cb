#!/usr/bin/env python
"""Why MADDPG falls below Greedy: each factor varied alone around one configuration, on n4m6.

The baseline is the first search round's MADDPG choice (actor lr 2.906e-4, critic lr twice it,
width 64, discount 0.9742, explore_eps 0.05) and MADDPGConfig's defaults for the rest (train_every
4, gradient_steps 1, tau 0.01, temperature 1). Each factor takes its values with every other
setting at the baseline's: the learning rate (critic lr kept at twice the actors'), the
update-to-data ratio (train_every), the target networks' Polyak rate (tau), the exploration
(explore_eps, and the Gumbel-softmax temperature). Every run trains a quarter of Table I's
budget (164,280 control steps) with training seed 0 and validates every 20,000 steps on
``VAL_EPISODES`` validation episodes (its learning curve, ``validation.csv``); then its best and
its final checkpoints are evaluated on 30 episodes of the development evaluation split
(``amot-mj evaluate --split evaluation``), and Greedy on the same episodes.

    nice -n 19 python scripts/maddpg_diagnosis.py            # train what is missing, 2 at a time
    python scripts/maddpg_diagnosis.py --report              # evaluate and write the results only

Resumable: a run folder with ``summary.json`` is done; one with a checkpoint resumes from it (its
replay buffer refills). Run folders live under ``runs/maddpg_diagnosis/`` (not committed);
``results/maddpg_diagnosis/`` gets ``summary.json``, each run's ``validation.csv``,
``summary.json`` and ``config.json`` (``trainings/<run>/``), every evaluation's per-episode JSON
(``eval/``), ``curves.png`` and ``bars.png``.
"""

from __future__ import annotations

import argparse
import json
import shutil
import subprocess
import sys
import time
from pathlib import Path

import numpy as np

from amot_mj.text import plural

ROOT = Path(__file__).resolve().parent.parent
PRESET = "n4m6"
TOTAL_STEPS = 657_120 // 4  # a quarter of Table I's budget per preset
EVAL_EVERY = 20_000
VAL_EPISODES = 20
DEV_EPISODES = 30
DEV_SPLIT = "evaluation"  # the development evaluation split (amot_mj/seeds.py)
BASE = {"actor_lr": 2.906e-4, "hidden": 64, "gamma": 0.9742, "explore_eps": 0.05,
        "train_every": 4, "gradient_steps": 1, "tau": 0.01, "temperature": 1.0}
FACTORS = {  # factor -> (setting, values); the baseline's value is one of each factor's lines
    "learning rate": ("actor_lr", [1e-4, 2.906e-4, 1e-3, 2.334e-3]),
    "update-to-data ratio": ("train_every", [1, 4, 16]),
    "target-network rate": ("tau", [0.001, 0.01, 0.05]),
    "exploration": ("explore_eps", [0.02, 0.05, 0.1, 0.3]),
    "temperature": ("temperature", [0.5, 1.0, 2.0]),
}
LABELS = {"actor_lr": "actor lr", "train_every": "train_every", "tau": "tau",
          "explore_eps": "explore_eps", "temperature": "temperature"}


def run_name(setting: str | None = None, value=None) -> str:
    """The run folder's name: ``base``, or the one setting that differs from the baseline."""
    if setting is None or BASE[setting] == value:
        return "base"
    return f"{setting}_{value:g}"


def configs() -> dict[str, dict]:
    """Every distinct run: name -> its settings (the baseline with at most one change)."""
    out = {"base": dict(BASE)}
    for setting, values in FACTORS.values():
        for v in values:
            out.setdefault(run_name(setting, v), {**BASE, setting: v})
    return out


def train(name: str, runs: Path) -> None:
    """Train one configuration into ``runs/<name>`` (resuming a started one)."""
    from amot_mj.config import load_config
    from amot_mj.io import atomic_write_json
    from amot_mj.locks import hold_run
    from amot_mj.marl.maddpg import MADDPGConfig, train_maddpg

    s = configs()[name]
    hp = MADDPGConfig(total_steps=TOTAL_STEPS, n_envs=8, seed=0, critic_lr=2 * s["actor_lr"],
                      eval_every=EVAL_EVERY, eval_episodes=VAL_EPISODES,
                      checkpoint_every=EVAL_EVERY, **s)
    run_dir = runs / name
    resume = (run_dir / "checkpoints" / "latest.pt").is_file()
    with hold_run(run_dir):
        res = train_maddpg(load_config(PRESET), run_dir, hp, resume=resume, progress=False)
        atomic_write_json(run_dir / "summary.json", res)
    print(f"{name}: {plural(res['num_timesteps'], 'step')}, {res['wall_s']:.0f} s", flush=True)


def train_all(names: list[str], runs: Path, jobs: int) -> None:
    """Train every run without ``summary.json``, ``jobs`` processes at a time, each logging to
    ``runs/<name>.log``."""
    todo = [n for n in names if not (runs / n / "summary.json").is_file()]
    running: list[tuple[str, subprocess.Popen]] = []
    runs.mkdir(parents=True, exist_ok=True)
    while todo or running:
        while todo and len(running) < jobs:
            name = todo.pop(0)
            log = open(runs / f"{name}.log", "a")  # noqa: SIM115 (closed with the process)
            print(f"training {name}", flush=True)
            running.append((name, subprocess.Popen(
                [sys.executable, __file__, "--train", name, "--runs-dir", str(runs)],
                stdout=log, stderr=subprocess.STDOUT, cwd=ROOT)))
        time.sleep(5)
        for item in list(running):
            if item[1].poll() is not None:
                running.remove(item)
                print(f"{item[0]}: exit {item[1].returncode}", flush=True)


def evaluate(method: str, out: Path, split: str, episodes: int, path: Path | None = None) -> dict:
    """``amot-mj evaluate`` of one method into ``out`` (kept when it exists); its JSON."""
    if not out.is_file():
        out.parent.mkdir(parents=True, exist_ok=True)
        cmd = [sys.executable, "-m", "amot_mj.commands", "evaluate", "--preset", PRESET,
               "--methods", method, "--split", split, "--episodes", str(episodes),
               "--out", str(out), "--no-progress"]
        if path is not None:  # relative to the repository: the results name no machine's path
            cmd += ["--path", str(path.relative_to(ROOT) if path.is_relative_to(ROOT) else path)]
        subprocess.run(cmd, check=True, cwd=ROOT, stdout=subprocess.DEVNULL)
    (res,) = json.loads(out.read_text())["results"]  # one method
    return res


def vdm2c(res: dict) -> dict:
    """The mean and std over episodes of a result's VDM2C (percent), its seeds and episodes."""
    return {"mean": res["vdm2c"]["mean"], "std": res["vdm2c"]["std"], "seeds": res["seeds"],
            "episodes": [100 * v for v in res["per_episode"]["vdm2c"]]}


def paired(a: dict, b: dict) -> dict:
    """``a`` minus ``b`` over the same episodes: the mean and its standard error."""
    d = np.array(a["episodes"]) - np.array(b["episodes"])
    return {"mean": float(d.mean()), "se": float(d.std(ddof=1) / np.sqrt(len(d)))}


def curve(run_dir: Path) -> tuple[list[int], list[float]]:
    """A run's validation curve: steps and VDM2C (percent)."""
    rows = [line.split(",") for line in (run_dir / "validation.csv").read_text().split()[1:]]
    return [int(r[0]) for r in rows], [100 * float(r[1]) for r in rows]


def report(names: list[str], runs: Path, out: Path) -> dict:
    """Evaluate every finished run and Greedy, write ``summary.json`` and the figures."""
    greedy_dev = vdm2c(evaluate("greedy", out / "eval" / "greedy.json", DEV_SPLIT, DEV_EPISODES))
    greedy_val = vdm2c(evaluate("greedy", out / "eval" / "greedy_validation.json", "validation",
                                VAL_EPISODES))
    rows, missing = {}, []
    for name in names:
        run_dir = runs / name
        if not (run_dir / "summary.json").is_file():
            missing.append(name)
            continue
        steps, val = curve(run_dir)
        half = [v for s, v in zip(steps, val, strict=True) if s > TOTAL_STEPS / 2]
        keep = out / "trainings" / name
        keep.mkdir(parents=True, exist_ok=True)
        for f in ("validation.csv", "config.json", "summary.json"):
            shutil.copy(run_dir / f, keep / f)
        summary = json.loads((run_dir / "summary.json").read_text())
        rows[name] = {
            "settings": configs()[name],
            "best": vdm2c(evaluate("maddpg", out / "eval" / f"{name}_best.json", DEV_SPLIT,
                                   DEV_EPISODES, run_dir / "best")),
            "final": vdm2c(evaluate("maddpg", out / "eval" / f"{name}_final.json", DEV_SPLIT,
                                    DEV_EPISODES, run_dir / "final")),
            "best_step": int(steps[int(np.argmax(val))]),  # the first of equal maxima, as kept
            "val_best": max(val), "val_final": val[-1],
            "val_second_half_std": float(np.std(half)), "val_steps": steps, "val_vdm2c": val,
            "wall_s": summary["wall_s"]}
    for r in rows.values():  # the same development episodes: paired against the baseline
        for key in ("best", "final"):
            if "base" in rows:
                r[key]["minus_base"] = paired(r[key], rows["base"]["best"])
            r[key]["minus_greedy"] = paired(r[key], greedy_dev)
    res = {"preset": PRESET, "total_steps": TOTAL_STEPS, "seed": 0, "eval_every": EVAL_EVERY,
           "val_episodes": VAL_EPISODES, "dev_split": DEV_SPLIT, "dev_episodes": DEV_EPISODES,
           "baseline": BASE, "critic_lr": "2 x actor_lr",
           "factors": {f: {"setting": s, "values": v, "runs": [run_name(s, x) for x in v]}
                       for f, (s, v) in FACTORS.items()},
           "greedy": {"dev": greedy_dev, "validation": greedy_val}, "runs": rows,
           "missing": missing}
    from amot_mj.io import atomic_write_json

    atomic_write_json(out / "summary.json", res)
    figures(res, out)
    return res


def figures(res: dict, out: Path) -> None:
    """``curves.png``: one panel per factor, validation VDM2C against steps, one line per value,
    Greedy dashed; ``bars.png``: every run's best and final checkpoint on the development split."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    rows, factors = res["runs"], res["factors"]
    fig, axes = plt.subplots(1, len(factors), figsize=(4.2 * len(factors), 3.6), sharey=True)
    for ax, (factor, f) in zip(axes, factors.items(), strict=True):
        for v, name in zip(f["values"], f["runs"], strict=True):
            if name in rows:
                r = rows[name]
                ax.plot(np.array(r["val_steps"]) / 1e3, r["val_vdm2c"], marker="o", ms=3,
                        label=f"{v:g}" + (" (base)" if name == "base" else ""))
        ax.axhline(res["greedy"]["validation"]["mean"], color="k", ls="--", lw=1, label="Greedy")
        ax.set_title(f"{factor} ({LABELS[f['setting']]})")
        ax.set_xlabel("control steps (thousands)")
        ax.legend(fontsize=7)
        ax.grid(alpha=0.3)
    axes[0].set_ylabel(f"validation VDM2C ({plural(res['val_episodes'], 'episode')})")
    top = max([max(r["val_vdm2c"]) for r in rows.values()] + [res["greedy"]["validation"]["mean"]])
    axes[0].set_ylim(top - 35, top + 2)  # points further down run off the panel (the table has them)
    fig.tight_layout()
    fig.savefig(out / "curves.png", dpi=120)
    plt.close(fig)

    names = [n for n in order(res) if n in rows]
    fig, ax = plt.subplots(figsize=(max(6, 0.7 * len(names)), 3.8))
    x = np.arange(len(names))
    for dx, key in ((-0.2, "best"), (0.2, "final")):
        ax.bar(x + dx, [rows[n][key]["mean"] for n in names], 0.4, label=f"{key} checkpoint",
               yerr=[rows[n][key]["std"] / np.sqrt(res["dev_episodes"]) for n in names],
               capsize=2)
    ax.axhline(res["greedy"]["dev"]["mean"], color="k", ls="--", lw=1, label="Greedy")
    ax.set_xticks(x, names, rotation=45, ha="right", fontsize=8)
    ax.set_ylabel(f"VDM2C, {plural(res['dev_episodes'], 'development episode')}")
    means = [rows[n][k]["mean"] for n in names for k in ("best", "final")]
    if means:
        ax.set_ylim(max(0, min(means + [res["greedy"]["dev"]["mean"]]) - 5), None)
    ax.legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(out / "bars.png", dpi=120)
    plt.close(fig)


def order(res: dict) -> list[str]:
    """The runs in the factors' order, each once."""
    seen = []
    for f in res["factors"].values():
        seen += [n for n in f["runs"] if n not in seen]
    return seen


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    p.add_argument("--runs-dir", default="runs/maddpg_diagnosis")
    p.add_argument("--out", default="results/maddpg_diagnosis")
    p.add_argument("--jobs", type=int, default=2, help="trainings at a time")
    p.add_argument("--only", nargs="+", help="these runs only (default: every one)")
    p.add_argument("--report", action="store_true", help="no training: evaluate and report")
    p.add_argument("--train", help=argparse.SUPPRESS)  # one run, in this process
    a = p.parse_args(argv)
    runs, out = ROOT / a.runs_dir, ROOT / a.out
    if a.train:
        train(a.train, runs)
        return 0
    names = a.only or list(configs())
    unknown = set(names) - set(configs())
    if unknown:
        p.error(f"unknown runs {sorted(unknown)}; known: {list(configs())}")
    t0 = time.perf_counter()
    if not a.report:
        train_all(names, runs, a.jobs)
    res = report(list(configs()), runs, out)
    print(f"{plural(len(res['runs']), 'run')} reported, {len(res['missing'])} missing "
          f"({time.perf_counter() - t0:.0f} s)", flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
