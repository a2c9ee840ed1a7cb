"""Sweeps: every training of a comparison, from one YAML file, on Ray (local or a cluster).

A sweep file names the presets, the training seeds, the executor phase (shared by every preset
of a seed) and the methods with their budgets and arguments::

    name: smoke
    presets: [n4m5, n6m5]
    seeds: [0, 1]
    executors: {k: [1, 2], total_steps: 256, args: {n_envs: 2, net_arch: [16]}}
    methods:
      hrl:   {total_steps: 64, args: {n_envs: 2}}        # coordinator decisions
      mappo: {total_steps: match, args: {n_envs: 2}}      # the hierarchy's control steps
    evaluate: {episodes: 2}

Each training is one of the project's training scripts, run as a Ray task in a subprocess, in
``<runs>/<name>/seed<s>/...``. A training whose ``summary.json`` records its full budget is
skipped (nothing is retrained, no checkpoint rewritten); one whose folder exists without it was
interrupted and continues with ``--resume``. ``total_steps: match`` gives a baseline exactly the
hierarchy's environment control steps (its executors' steps counted in full, plus its
coordinator's decisions times ``coordinator_period``).
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
from dataclasses import dataclass, field
from pathlib import Path

import yaml

from amot_mj.errors import ConfigError, FileFormatError
from amot_mj.io import atomic_write_json, read_json

ROOT = Path(__file__).resolve().parents[1]
SCRIPTS = ROOT / "scripts"
METHODS = ("hrl", "hrl_bc", "mappo", "maddpg")  # hrl_bc: the imitation-then-PPO variant
SWEEP_KEYS = {"name", "presets", "seeds", "executors", "methods", "evaluate", "runs_dir"}


@dataclass
class Job:
    """One training: a script, its arguments, where it writes, and its budget."""

    key: str  # e.g. "seed0/executors/k1", "seed0/mappo_n4m5"
    script: str
    args: list[str]
    run_dir: Path
    total_steps: int
    deps: list[str] = field(default_factory=list)

    def state(self) -> str:
        """'done', 'partial' (interrupted: resume it) or 'new'."""
        summary = self.run_dir / "summary.json"
        if summary.is_file():
            s = read_json(summary, "run summary", ("num_timesteps",))
            if s["num_timesteps"] >= self.total_steps:
                return "done"
        return "partial" if (self.run_dir / "config.json").is_file() else "new"

    def command(self) -> list[str]:
        resume = ["--resume"] if self.state() == "partial" else []
        return [sys.executable, str(SCRIPTS / self.script), *self.args, *resume, "--no-progress"]


def _flag_args(args: dict) -> list[str]:
    out = []
    for k, v in (args or {}).items():
        flag = "--" + k.replace("_", "-")
        if isinstance(v, bool):
            out.append(flag if v else "--no-" + k.replace("_", "-"))
        elif isinstance(v, (list, tuple)):
            out += [flag, *map(str, v)]
        else:
            out += [flag, str(v)]
    return out


def load_sweep(path: str | Path) -> dict:
    """Read and check a sweep file (ConfigError naming what is wrong)."""
    path = Path(path)
    try:
        spec = yaml.safe_load(path.read_text())
    except FileNotFoundError:
        raise ConfigError(f"sweep file {path} does not exist") from None
    except yaml.YAMLError as err:
        raise ConfigError(f"sweep file {path} is not valid YAML ({err})") from None
    if not isinstance(spec, dict):
        raise ConfigError(f"sweep file {path} must hold a mapping")
    unknown = sorted(set(spec) - SWEEP_KEYS)
    missing = sorted({"name", "presets", "seeds", "methods"} - set(spec))
    if unknown or missing:
        raise ConfigError(f"sweep file {path}: unknown keys {unknown}, missing keys {missing}; "
                          f"allowed: {sorted(SWEEP_KEYS)}")
    bad = sorted(set(spec["methods"]) - set(METHODS))
    if bad:
        raise ConfigError(f"sweep file {path}: unknown method(s) {bad}; use {METHODS}")
    if {"hrl", "hrl_bc"} & set(spec["methods"]) and "executors" not in spec:
        raise ConfigError(f"sweep file {path}: methods hrl and hrl_bc need an 'executors' section")
    from amot_mj.config import load_config

    for p in spec["presets"]:
        load_config(p)
    return spec


def plan(spec: dict, runs_dir: str | Path) -> list[Job]:
    """Every training of the sweep, in an order where each job follows its dependencies."""
    from amot_mj.config import load_config

    root = Path(runs_dir) / spec["name"]
    jobs: list[Job] = []
    methods = spec["methods"]
    for seed in spec["seeds"]:
        sdir = root / f"seed{seed}"
        ex_keys, ex_steps = [], 0
        if {"hrl", "hrl_bc"} & set(methods):
            ex = spec["executors"]
            for k in ex["k"]:
                key = f"seed{seed}/executors/k{k}"
                jobs.append(Job(key, "train_executor.py",
                                ["--k", str(k), "--runs-dir", str(sdir), "--run-name", "executors",
                                 "--total-steps", str(ex["total_steps"]), "--seed", str(seed),
                                 *_flag_args(ex.get("args"))],
                                sdir / "executors" / f"k{k}", int(ex["total_steps"])))
                ex_keys.append(key)
                ex_steps += _sb3_rounded(ex["total_steps"], ex.get("args", {}), 8, 256)
        for preset in spec["presets"]:
            cfg = load_config(preset)
            hrl_steps = None
            for method, run_name in (("hrl", f"coordinator_{preset}"),
                                     ("hrl_bc", f"coordinator_bc_{preset}")):
                if method not in methods:
                    continue
                h = methods[method]
                decisions = _sb3_rounded(h["total_steps"], h.get("args", {}), 4, 128)
                decisions += int(h.get("args", {}).get("bc_decisions", 0))
                steps = ex_steps + decisions * cfg.coordinator_period
                if method == "hrl":
                    hrl_steps = steps
                jobs.append(Job(f"seed{seed}/{run_name}", "train_coordinator.py",
                                ["--preset", preset, "--executors", str(sdir / "executors"),
                                 "--runs-dir", str(sdir), "--run-name", run_name,
                                 "--total-steps", str(h["total_steps"]), "--seed", str(seed),
                                 *_flag_args(h.get("args"))],
                                sdir / run_name, int(h["total_steps"]), deps=list(ex_keys)))
            for algo in ("mappo", "maddpg"):
                if algo not in methods:
                    continue
                m = methods[algo]
                steps = m["total_steps"]
                if steps == "match":
                    if hrl_steps is None:
                        raise ConfigError(f"{algo}: total_steps 'match' needs method hrl")
                    steps = hrl_steps
                jobs.append(Job(f"seed{seed}/{algo}_{preset}", "train_marl.py",
                                ["--algo", algo, "--preset", preset, "--runs-dir", str(sdir),
                                 "--total-steps", str(steps), "--seed", str(seed),
                                 *_flag_args(m.get("args"))],
                                sdir / f"{algo}_{preset}", int(steps)))
    return jobs


def _sb3_rounded(total: int, args: dict, n_envs: int, n_steps: int) -> int:
    """SB3 PPO collects whole rollouts: the steps a run really takes for a budget. ``n_envs``
    and ``n_steps`` are the script's defaults, overridden by ``args``."""
    n_envs = int(args.get("n_envs", n_envs))
    n_steps = int(args.get("n_steps", n_steps))
    per = n_envs * n_steps
    return -(-int(total) // per) * per


def _run(command: list[str], log: str) -> int:
    Path(log).parent.mkdir(parents=True, exist_ok=True)
    with open(log, "a") as f:
        return subprocess.run(command, stdout=f, stderr=subprocess.STDOUT, cwd=ROOT,
                              env={**os.environ, "MUJOCO_GL": os.environ.get("MUJOCO_GL", "egl")}
                              ).returncode


def run_sweep(spec: dict, runs_dir: str | Path, address: str | None = None,
              max_parallel: int | None = None, log=print) -> dict:
    """Run every unfinished training of ``spec`` on Ray; returns {job key: state before}."""
    import ray

    jobs = plan(spec, runs_dir)
    before = {j.key: j.state() for j in jobs}
    todo = [j for j in jobs if before[j.key] != "done"]
    log(f"sweep {spec['name']}: {len(jobs)} trainings, {len(jobs) - len(todo)} done, "
        f"{sum(before[j.key] == 'partial' for j in todo)} to resume, "
        f"{sum(before[j.key] == 'new' for j in todo)} new")
    if not todo:
        return before
    started = not ray.is_initialized()
    if started:
        ray.init(address=address, num_cpus=None if address else (max_parallel or os.cpu_count()),
                 include_dashboard=False, log_to_driver=False, configure_logging=False)
    task = ray.remote(num_cpus=1)(_run)
    refs: dict[str, object] = {}
    try:
        pending = list(todo)
        while pending or refs:
            ready = [j for j in pending if all(d not in refs and _done(d, jobs) for d in j.deps)]
            for j in ready:
                pending.remove(j)
                refs[j.key] = task.remote(j.command(), str(j.run_dir.parent / "logs" /
                                                           f"{j.run_dir.name}.log"))
                log(f"  started {j.key} ({before[j.key]})")
            if not refs:
                blocked = [j.key for j in pending]
                raise FileFormatError(f"sweep {spec['name']}: jobs {blocked} wait on trainings "
                                      "that failed; see their logs")
            done, _ = ray.wait(list(refs.values()), num_returns=1)
            key = next(k for k, r in refs.items() if r == done[0])
            rc = ray.get(refs.pop(key))
            job = next(j for j in jobs if j.key == key)
            if rc != 0:
                raise FileFormatError(f"training {key} failed (exit {rc}); see "
                                      f"{job.run_dir.parent / 'logs' / (job.run_dir.name + '.log')}")
            log(f"  finished {key}")
    finally:
        if started:
            ray.shutdown()
    return before


def _done(key: str, jobs: list[Job]) -> bool:
    return next(j for j in jobs if j.key == key).state() == "done"


def write_manifest(spec: dict, runs_dir: str | Path, out: str | Path) -> Path:
    """What the sweep trained, with each run's budget and wall time (for the README)."""
    rows = []
    for j in plan(spec, runs_dir):
        s = j.run_dir / "summary.json"
        summary = json.loads(s.read_text()) if s.is_file() else {}
        rows.append({"key": j.key, "run_dir": str(j.run_dir), "total_steps": j.total_steps,
                     "state": j.state(), "wall_s": summary.get("wall_s"),
                     "env_steps": summary.get("env_steps")})
    return atomic_write_json(out, {"sweep": spec["name"], "runs": rows})
