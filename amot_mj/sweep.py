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
hierarchy's environment control steps (its executors' steps counted in full, demonstrations
included, plus its coordinator's decisions times ``coordinator_period``).

``mappo_bc`` (MAPPO + imitation) clones the ``scripted`` policy first; its ``bc_steps`` default to
the hierarchy's executors' demonstration steps (every k's ``bc_steps``), counted in its budget.

An optional ``validation`` section sets how every learned method keeps its best checkpoint: an
evaluation on the first ``episodes`` validation seeds every ``every`` environment control steps
(the coordinators every ``every / coordinator_period`` decisions), the same for all::

    validation: {every: 50000, episodes: 10}

An optional ``search`` section gives every learned method the same hyperparameter search: the
same number of trials, each with the same ``fraction`` of its method's main budget (counted as
the main run is: a hierarchy trial trains its own executors at that fraction, shared by the
hierarchy's trials, and counts their steps), trained on the search presets with one training
seed and scored on validation seeds only. Random search: trial t of every method maps the same
uniform draws (``sampler_seed``, t) through that method's ranges, in the order the ranges are
listed (so the i-th range of each method plays the same role: learning rate, discount,
exploration, width)::

    search:
      presets: [n4m6]        # where the trials run (default: every preset of the sweep)
      seed: 0                # their training seed
      fraction: 0.25         # of each method's main budget
      trials: 8
      sampler_seed: 0
      val_episodes: 10
      space:                 # name: [log, lo, hi] | [uniform, lo, hi] | [choice, a, b, ...]
        hrl:    {learning_rate: [log, 5.0e-5, 5.0e-3], gamma: [horizon, 0.9, 0.995, 5], ...}
        mappo:  {lr: [log, 5.0e-5, 5.0e-3], gamma: [horizon, 0.9, 0.995, 1], ...}
        maddpg: {lr: [log, ...], critic_lr: [times, lr, 2], ...}

``[horizon, lo, hi, k]`` draws a per-control-step discount in [lo, hi] (uniform in log(1 - gamma))
and gives its k-th power (k = coordinator_period for a per-decision discount); ``[times, name,
f]`` is f times another drawn value and draws nothing. An older form lists the trials by hand
(``env_steps`` and ``trials: {method: [args, ...]}``).

The best trial of each method (by validation VDM2C; ties to the earlier trial) on each search
preset sets that method's arguments for that preset; with one search preset, for every preset.
The variants take their base method's choice: ``hrl_bc`` that of ``hrl``, ``mappo_bc`` that of
``mappo``. The trials, their scores and the choice are written to ``<results>/search/``; the
main trainings start once the choice is known.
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
METHODS = ("hrl", "hrl_bc", "mappo", "mappo_bc", "maddpg")  # *_bc: imitation, then RL
BASE = {"hrl_bc": "hrl", "mappo_bc": "mappo"}  # a variant takes its base method's search choice
SWEEP_KEYS = {"name", "presets", "seeds", "executors", "methods", "evaluate", "runs_dir", "search",
              "validation"}
SEARCH_KEYS = {"presets", "seed", "env_steps", "val_episodes", "trials", "fraction", "space",
               "sampler_seed"}
DISTRIBUTIONS = ("log", "uniform", "choice", "horizon", "times")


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
    if "mappo_bc" in spec["methods"] and "executors" not in spec and \
            "bc_steps" not in (spec["methods"]["mappo_bc"].get("args") or {}):
        raise ConfigError(f"sweep file {path}: mappo_bc needs args.bc_steps, or an 'executors' "
                          "section whose demonstration steps it matches")
    v = spec.get("validation")
    if v is not None and (not isinstance(v, dict) or set(v) - {"every", "episodes"} or not all(
            isinstance(v.get(k, 1), int) and not isinstance(v.get(k, 1), bool)
            and v.get(k, 1) >= 1 for k in ("every", "episodes"))):
        raise ConfigError(f"sweep file {path}: 'validation' must be {{every: <control steps>, "
                          f"episodes: <n>}} with integers >= 1, got {v!r}")
    from amot_mj.config import load_config

    for p in spec["presets"]:
        load_config(p)
    if "search" in spec:
        _check_search(spec, path)
    return spec


def _check_search(spec: dict, path) -> None:
    s = spec["search"]
    if not isinstance(s, dict) or "trials" not in s:
        raise ConfigError(f"sweep file {path}: 'search' must be a mapping with 'trials' "
                          f"(allowed keys {sorted(SEARCH_KEYS)})")
    unknown = sorted(set(s) - SEARCH_KEYS)
    if unknown:
        raise ConfigError(f"sweep file {path}: unknown search keys {unknown}; allowed "
                          f"{sorted(SEARCH_KEYS)}")
    learned = sorted(set(spec["methods"]) - set(BASE))
    if isinstance(s["trials"], int) and not isinstance(s["trials"], bool):
        if s["trials"] < 1 or "space" not in s or "fraction" not in s or "env_steps" in s:
            raise ConfigError(f"sweep file {path}: a random search needs trials >= 1, 'space' "
                              "and 'fraction' (and no 'env_steps')")
        f = s["fraction"]
        if isinstance(f, bool) or not isinstance(f, (int, float)) or not 0 < f <= 1:
            raise ConfigError(f"sweep file {path}: search fraction {f!r} must be in (0, 1]")
        space = s["space"]
        if not isinstance(space, dict) or sorted(space) != learned:
            raise ConfigError(f"sweep file {path}: search space must name exactly the learned "
                              f"methods {learned} (variants take their base method's choice)")
        for m, ranges in space.items():
            if not isinstance(ranges, dict) or not ranges:
                raise ConfigError(f"sweep file {path}: search space of {m} must map argument "
                                  "names to ranges")
            for name, r in ranges.items():
                _check_range(path, m, name, r, ranges)
        return
    if "env_steps" not in s:
        raise ConfigError(f"sweep file {path}: a search with listed trials needs 'env_steps'")
    trials = s["trials"]
    if not isinstance(trials, dict) or sorted(trials) != learned:
        raise ConfigError(f"sweep file {path}: search trials must name exactly the learned "
                          f"methods {learned} (hrl_bc takes hrl's choice), got "
                          f"{sorted(trials) if isinstance(trials, dict) else trials!r}")
    counts = {m: len(t) if isinstance(t, list) else -1 for m, t in trials.items()}
    if len(set(counts.values())) != 1 or min(counts.values()) < 1:
        raise ConfigError(f"sweep file {path}: every method needs the same number (>= 1) of "
                          f"search trials, a list of argument mappings; got {counts}")
    for m, t in trials.items():
        if not all(isinstance(x, dict) for x in t):
            raise ConfigError(f"sweep file {path}: search trials of {m} must be mappings of "
                              "script arguments")
    bad = sorted(set(s.get("presets", [])) - set(spec["presets"]))
    if bad:
        raise ConfigError(f"sweep file {path}: search presets {bad} are not presets of the sweep")


def _check_range(path, method: str, name: str, r, ranges: dict) -> None:
    where = f"sweep file {path}: search range {method}.{name}"
    if not isinstance(r, list) or len(r) < 2 or r[0] not in DISTRIBUTIONS:
        raise ConfigError(f"{where} must be a list [kind, ...] with kind in {DISTRIBUTIONS}, "
                          f"got {r!r}")
    kind, args = r[0], r[1:]
    num = all(isinstance(x, (int, float)) and not isinstance(x, bool) for x in args)
    ok = {"log": num and len(args) == 2 and 0 < args[0] < args[1],
          "uniform": num and len(args) == 2 and args[0] < args[1],
          "horizon": num and len(args) == 3 and 0 < args[0] < args[1] < 1 and args[2] >= 1,
          "choice": len(args) >= 1,
          "times": len(args) == 2 and args[0] in ranges and ranges[args[0]][0] != "times"
                   and isinstance(args[1], (int, float))}[kind]
    if not ok:
        raise ConfigError(f"{where} = {r!r} is not a valid {kind} range (log: [log, lo, hi] with "
                          "0 < lo < hi; horizon: [horizon, lo, hi, k] with 0 < lo < hi < 1; "
                          "times: [times, other, factor])")


def draw_trials(search: dict) -> dict:
    """{method: [args of trial 0, 1, ...]}: the listed trials, or the random search's draws
    (trial t of every method maps the same uniforms through its own ranges)."""
    import numpy as np

    if isinstance(search["trials"], dict):
        return search["trials"]
    out = {}
    for method, ranges in search["space"].items():
        trials = []
        for t in range(search["trials"]):
            u = np.random.default_rng([int(search.get("sampler_seed", 0)), t]).random(16)
            args, i = {}, 0
            for name, (kind, *a) in ranges.items():
                if kind == "times":
                    continue
                x = float(u[i])
                i += 1
                if kind == "log":
                    v = float(np.exp(np.log(a[0]) + x * (np.log(a[1]) - np.log(a[0]))))
                elif kind == "uniform":
                    v = float(a[0] + x * (a[1] - a[0]))
                elif kind == "horizon":  # log(1 - gamma) uniform, then the k-th power
                    lo, hi = np.log(1 - a[1]), np.log(1 - a[0])
                    v = float((1 - np.exp(lo + x * (hi - lo))) ** a[2])
                else:
                    v = a[min(int(x * len(a)), len(a) - 1)]
                args[name] = float(f"{v:.4g}") if isinstance(v, float) else v
            for name, (kind, *a) in ranges.items():
                if kind == "times":
                    args[name] = float(f"{args[a[0]] * a[1]:.4g}")
            trials.append(args)
        out[method] = trials
    return out


def _executor_steps(spec: dict, fraction: float = 1.0) -> int:
    """Environment control steps of one seed's executors, all k (demonstrations included), at
    ``fraction`` of their budget (a search trial's executors)."""
    ex = _executors_at(spec["executors"], fraction)
    per = _sb3_rounded(ex["total_steps"], ex.get("args", {}), 8, 256)
    return len(ex["k"]) * (per + int(ex.get("args", {}).get("bc_steps", 0)))


def _executors_at(ex: dict, fraction: float) -> dict:
    """The executor section at ``fraction`` of its budget (PPO and demonstration steps, and the
    evaluation / checkpoint intervals with them)."""
    if fraction == 1.0:
        return ex
    args = dict(ex.get("args") or {})
    for k in ("bc_steps", "eval_every", "checkpoint_every"):
        if k in args:
            args[k] = max(1, int(round(args[k] * fraction)))
    return {**ex, "total_steps": max(1, int(round(ex["total_steps"] * fraction))), "args": args}


def demonstration_steps(spec: dict) -> int:
    """The hierarchy's executors' demonstration control steps (every k), which ``mappo_bc``
    gets too unless its args set ``bc_steps``."""
    ex = spec.get("executors") or {}
    return len(ex.get("k", [])) * int((ex.get("args") or {}).get("bc_steps", 0))


def _validation_args(spec: dict, method: str, period: int) -> dict:
    """The sweep's best-checkpoint cadence as the method's script arguments."""
    v = spec.get("validation")
    if v is None:
        return {}
    every = int(v.get("every", 50_000))
    return {"eval_every": max(1, every // period) if method in ("hrl", "hrl_bc") else every,
            "eval_episodes": int(v.get("episodes", 10))}


def _args_for(spec: dict, method: str, preset: str, choice: dict | None) -> dict:
    """The method's arguments from the sweep file, overridden by the search's choice."""
    args = dict(spec["methods"][method].get("args") or {})
    if choice is not None:
        key = BASE.get(method, method)
        pick = choice.get(f"{key}/{preset}", choice.get(f"{key}/*"))
        if pick is None:
            raise ConfigError(f"search choice has no entry for {key} on {preset}")
        # the imitation variant trains with SB3's joint PPO: it takes hrl's learning rate only
        args.update({k: v for k, v in pick["args"].items()
                     if method != "hrl_bc" or k != "credit"})
    if method == "mappo_bc":
        args.setdefault("bc_steps", demonstration_steps(spec))
    return args


def search_jobs(spec: dict, runs_dir: str | Path) -> list[Job]:
    """The search's trials (empty without a ``search`` section), after the executors of the
    hierarchy's trials where they have their own (a random search's ``fraction``)."""
    from amot_mj.config import load_config

    if "search" not in spec:
        return []
    s, root = spec["search"], Path(runs_dir) / spec["name"]
    seed = int(s.get("seed", 0))
    sdir = root / "search"
    trials = draw_trials(s)
    fraction = float(s["fraction"]) if "fraction" in s else None
    jobs = []
    if fraction is None:
        ex_dir = root / f"seed{seed}" / "executors"
        ex_keys = [f"seed{seed}/executors/k{k}" for k in spec.get("executors", {}).get("k", [])]
    else:
        ex_dir = sdir / "executors"
        ex_jobs = _executor_jobs_in(spec, sdir, seed, "search", fraction) if "hrl" in trials else []
        jobs += ex_jobs
        ex_keys = [j.key for j in ex_jobs]
    for preset in s.get("presets", spec["presets"]):
        cfg = load_config(preset)
        period = cfg.coordinator_period
        h_args = {**(spec["methods"].get("hrl", {}).get("args") or {})}
        if fraction is None:
            steps = int(s["env_steps"])
            decisions = _sb3_rounded(steps // period, h_args, 4, 128)
            if "hrl" in trials:  # the hierarchy's trial budget, as SB3 rounds it, sets everyone's
                steps = decisions * period
            h_total = steps // period
        else:
            h_total = max(1, int(round(int(spec["methods"]["hrl"]["total_steps"]) * fraction))) \
                if "hrl" in trials else 0
            decisions = _sb3_rounded(h_total, h_args, 4, 128) if "hrl" in trials else 0
            steps = _executor_steps(spec, fraction) + decisions * period
        for method, options in trials.items():
            for t, over in enumerate(options):
                args = {**(spec["methods"][method].get("args") or {}),
                        **_validation_args(spec, method, period), **over}
                name = f"{method}_{preset}_t{t}"
                if method == "hrl":
                    jobs.append(Job(f"search/{name}", "train_coordinator.py",
                                    ["--preset", preset, "--executors", str(ex_dir),
                                     "--runs-dir", str(sdir), "--run-name", name, "--total-steps",
                                     str(h_total), "--seed", str(seed), *_flag_args(args)],
                                    sdir / name, h_total, deps=ex_keys))
                else:
                    own = steps
                    if "hrl" not in trials and fraction is not None:
                        own = max(1, int(round(_main_steps(spec, method, preset) * fraction)))
                    jobs.append(Job(f"search/{name}", "train_marl.py",
                                    ["--algo", method, "--preset", preset, "--runs-dir", str(sdir),
                                     "--run-name", name, "--total-steps", str(own), "--seed",
                                     str(seed), *_flag_args(args)], sdir / name, own))
    return jobs


def _main_steps(spec: dict, method: str, preset: str) -> int:
    steps = spec["methods"][method]["total_steps"]
    if steps == "match":
        raise ConfigError(f"search: {method}'s budget is 'match', which needs the hierarchy's "
                          "trials in the search")
    return int(steps)


def _executor_jobs_in(spec: dict, sdir: Path, seed: int, prefix: str, fraction: float = 1.0):
    ex = _executors_at(spec["executors"], fraction)
    return [Job(f"{prefix}/executors/k{k}", "train_executor.py",
                ["--k", str(k), "--runs-dir", str(sdir), "--run-name", "executors",
                 "--total-steps", str(ex["total_steps"]), "--seed", str(seed),
                 *_flag_args(ex.get("args"))],
                sdir / "executors" / f"k{k}", int(ex["total_steps"]))
            for k in ex["k"]]


def executor_jobs(spec: dict, runs_dir: str | Path) -> list[Job]:
    """Every seed's executors (empty without the hierarchy)."""
    if not {"hrl", "hrl_bc"} & set(spec["methods"]):
        return []
    jobs, root = [], Path(runs_dir) / spec["name"]
    seeds = list(spec["seeds"])
    s = spec.get("search")
    if s is not None and "fraction" not in s and int(s.get("seed", 0)) not in seeds:
        seeds.append(int(s.get("seed", 0)))  # listed trials run over that seed's executors
    for seed in seeds:
        jobs += _executor_jobs_in(spec, root / f"seed{seed}", seed, f"seed{seed}")
    return jobs


def plan(spec: dict, runs_dir: str | Path, choice: dict | None = None) -> list[Job]:
    """Every main training of the sweep (executors first), in an order where each job follows
    its dependencies. With a ``search`` section, ``choice`` (what `choose` returned) must be
    given: it sets each method's searched arguments."""
    from amot_mj.config import load_config

    if "search" in spec and choice is None:
        raise ConfigError(f"sweep {spec['name']} has a search: plan its main trainings with the "
                          "search's choice (run the sweep, or read <results>/search/choice.json)")
    root = Path(runs_dir) / spec["name"]
    methods = spec["methods"]
    jobs: list[Job] = [j for j in executor_jobs(spec, runs_dir)
                       if int(j.key.split("/")[0][4:]) in spec["seeds"]]
    for seed in spec["seeds"]:
        sdir = root / f"seed{seed}"
        ex_keys = [j.key for j in jobs if j.key.startswith(f"seed{seed}/executors/")]
        ex_steps = _executor_steps(spec) if ex_keys else 0
        for preset in spec["presets"]:
            cfg = load_config(preset)
            hrl_steps = None
            for method, run_name in (("hrl", f"coordinator_{preset}"),
                                     ("hrl_bc", f"coordinator_bc_{preset}")):
                if method not in methods:
                    continue
                h = methods[method]
                h_args = {**_validation_args(spec, method, cfg.coordinator_period),
                          **_args_for(spec, method, preset, choice)}
                decisions = _sb3_rounded(h["total_steps"], h_args, 4, 128)
                decisions += int(h_args.get("bc_decisions", 0))
                steps = ex_steps + decisions * cfg.coordinator_period
                if method == "hrl":
                    hrl_steps = steps
                jobs.append(Job(f"seed{seed}/{run_name}", "train_coordinator.py",
                                ["--preset", preset, "--executors", str(sdir / "executors"),
                                 "--runs-dir", str(sdir), "--run-name", run_name,
                                 "--total-steps", str(h["total_steps"]), "--seed", str(seed),
                                 *_flag_args(h_args)],
                                sdir / run_name, int(h["total_steps"]), deps=list(ex_keys)))
            for method in ("mappo", "mappo_bc", "maddpg"):
                if method not in methods:
                    continue
                m = methods[method]
                steps = m["total_steps"]
                if steps == "match":
                    if hrl_steps is None:
                        raise ConfigError(f"{method}: total_steps 'match' needs method hrl")
                    steps = hrl_steps
                args = {**_validation_args(spec, method, 1),
                        **_args_for(spec, method, preset, choice)}
                algo = BASE.get(method, method)
                jobs.append(Job(f"seed{seed}/{method}_{preset}", "train_marl.py",
                                ["--algo", algo, "--preset", preset, "--runs-dir", str(sdir),
                                 "--run-name", f"{method}_{preset}",
                                 "--total-steps", str(steps), "--seed", str(seed),
                                 *_flag_args(args)],
                                sdir / f"{method}_{preset}", int(steps)))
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
              max_parallel: int | None = None, log=print,
              results_dir: str | Path | None = None) -> dict:
    """Run every unfinished training of ``spec`` on Ray; returns {job key: state before}.

    With a search: the executors and the trials first, then the trials' validation scores and
    the choice (`choose`, written under ``<results_dir>/search/``), then the main trainings.
    """
    import ray

    results_dir = Path(results_dir or f"results/{spec['name']}")
    stage1 = executor_jobs(spec, runs_dir) + search_jobs(spec, runs_dir)
    choice = read_choice(spec, results_dir)
    main = plan(spec, runs_dir, choice) if ("search" not in spec or choice) else []
    known = {j.key: j for j in stage1 + main}
    before = {k: j.state() for k, j in known.items()}
    todo = [j for j in known.values() if before[j.key] != "done"]
    log(f"sweep {spec['name']}: {len(known)} trainings"
        f"{'' if main or 'search' not in spec else ' before the search choice'}, "
        f"{len(known) - len(todo)} done, {sum(before[j.key] == 'partial' for j in todo)} to "
        f"resume, {sum(before[j.key] == 'new' for j in todo)} new")
    if not todo and (main or "search" not in spec):
        return before
    started = not ray.is_initialized()
    if started:
        ray.init(address=address, num_cpus=None if address else (max_parallel or os.cpu_count()),
                 include_dashboard=False, log_to_driver=False, configure_logging=False)
    try:
        if "search" in spec and not main:
            _run_jobs(spec, [j for j in stage1 if j.state() != "done"], stage1, log)
            choice = choose(spec, runs_dir, results_dir, log)
            main = plan(spec, runs_dir, choice)
            for j in main:
                before.setdefault(j.key, j.state())
        every = stage1 + [j for j in main if j.key not in {x.key for x in stage1}]
        _run_jobs(spec, [j for j in every if j.state() != "done"], every, log)
    finally:
        if started:
            ray.shutdown()
    return before


def _run_jobs(spec: dict, todo: list[Job], jobs: list[Job], log) -> None:
    """Run ``todo`` as Ray tasks, each once the jobs it depends on are done."""
    import ray

    task = ray.remote(num_cpus=1)(_run)
    refs: dict[str, object] = {}
    pending = list(todo)
    while pending or refs:
        ready = [j for j in pending if all(d not in refs and _done(d, jobs) for d in j.deps)]
        for j in ready:
            pending.remove(j)
            refs[j.key] = task.remote(j.command(), str(j.run_dir.parent / "logs" /
                                                       f"{j.run_dir.name}.log"))
            log(f"  queued {j.key} ({j.state()})")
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


def _done(key: str, jobs: list[Job]) -> bool:
    return next(j for j in jobs if j.key == key).state() == "done"


def read_choice(spec: dict, results_dir: str | Path) -> dict | None:
    """The search's choice from ``<results>/search/choice.json``, or None if not made yet."""
    f = Path(results_dir) / "search" / "choice.json"
    if "search" not in spec or not f.is_file():
        return None
    d = read_json(f, "search choice", ("sweep", "choice"),
                  "delete it; the next sweep run scores the trials again")
    if d["sweep"] != spec["name"] or d.get("trials") != draw_trials(spec["search"]):
        raise ConfigError(f"{f} was made for other search trials (sweep {d['sweep']!r}); delete "
                          "it and the search runs, or restore the sweep file it was made with")
    return d["choice"]


def choose(spec: dict, runs_dir: str | Path, results_dir: str | Path, log=print) -> dict:
    """Score every trial on validation seeds (cached per trial), pick each method's best, and
    write ``<results>/search/scores.json`` and ``choice.json``. Returns the choice."""
    from amot_mj.config import load_config
    from amot_mj.evaluate import evaluate

    s, out = spec["search"], Path(results_dir) / "search"
    n = int(s.get("val_episodes", 10))
    presets = s.get("presets", spec["presets"])
    scores, choice = {}, {}
    trials = draw_trials(s)
    for job in search_jobs(spec, runs_dir):
        if "/executors/" in job.key:
            continue
        name = job.run_dir.name
        method, preset, _ = name.rsplit("_", 2)  # <method>_<preset>_t<trial>
        f = out / f"{name}.json"
        if f.is_file() and read_json(f, "trial score", ("episodes",))["episodes"] == n:
            r = read_json(f, "trial score", ("vdm2c",))
        else:
            log(f"  scoring {name} on {n} validation episodes")
            r = evaluate(load_config(preset), method, n, path=job.run_dir, progress=False,
                         split="validation")
            atomic_write_json(f, r)
        scores.setdefault(f"{method}/{preset}", []).append(r["vdm2c"]["mean"])
    for key, vals in scores.items():
        method, preset = key.split("/")
        best = max(range(len(vals)), key=lambda i: (vals[i], -i))
        pick = {"trial": best, "args": trials[method][best], "val_vdm2c": vals[best]}
        choice[key if len(presets) > 1 else f"{method}/*"] = pick
    atomic_write_json(out / "scores.json", {"sweep": spec["name"], "val_episodes": n,
                                            "scores": scores})
    atomic_write_json(out / "choice.json", {"sweep": spec["name"], "trials": trials,
                                            "choice": choice})
    log(f"  search choice: {json.dumps(choice)}")
    return choice


def write_manifest(spec: dict, runs_dir: str | Path, out: str | Path,
                   results_dir: str | Path | None = None) -> Path:
    """What the sweep trained, with each run's budget and wall time (for the README)."""
    rows = []
    choice = read_choice(spec, results_dir or Path(out).parent)
    jobs = executor_jobs(spec, runs_dir) + search_jobs(spec, runs_dir)
    if "search" not in spec or choice is not None:
        jobs += [j for j in plan(spec, runs_dir, choice) if j.key not in {x.key for x in jobs}]
    for j in jobs:
        s = j.run_dir / "summary.json"
        summary = json.loads(s.read_text()) if s.is_file() else {}
        rows.append({"key": j.key, "run_dir": str(j.run_dir), "total_steps": j.total_steps,
                     "state": j.state(), "wall_s": summary.get("wall_s"),
                     "env_steps": summary.get("env_steps")})
    return atomic_write_json(out, {"sweep": spec["name"], "runs": rows})
