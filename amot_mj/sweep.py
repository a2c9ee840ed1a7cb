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

An optional ``search`` section gives every learned method the same hyperparameter search
effort: the same number of trials, each with the same short budget of environment control
steps, trained on the search presets with one training seed and scored on validation seeds
only::

    search:
      presets: [n4m5]        # where the trials run (default: every preset of the sweep)
      seed: 0                # their training seed
      env_steps: 150000      # each trial's budget (the hierarchy: coordinator decisions x period,
                             # over the seed's executors, which are trained once and not searched)
      val_episodes: 10
      trials:                # one list of argument overrides per learned method, equally long
        hrl:    [{learning_rate: 0.0005}, {learning_rate: 0.001}, {learning_rate: 0.002}]
        mappo:  [{lr: 0.00025}, {lr: 0.0005}, {lr: 0.001}]
        maddpg: [{lr: 0.00025, critic_lr: 0.0005}, {lr: 0.0005, critic_lr: 0.001}, ...]

The best trial of each method (by validation VDM2C; ties to the earlier trial) on each search
preset sets that method's arguments for that preset; with one search preset, for every preset.
``hrl_bc`` (a variant) takes the choice of ``hrl``. The scores and the choice are written to
``<results>/search/``; the main trainings start once the choice is known.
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
SWEEP_KEYS = {"name", "presets", "seeds", "executors", "methods", "evaluate", "runs_dir", "search"}
SEARCH_KEYS = {"presets", "seed", "env_steps", "val_episodes", "trials"}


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
    if "search" in spec:
        _check_search(spec, path)
    return spec


def _check_search(spec: dict, path) -> None:
    s = spec["search"]
    if not isinstance(s, dict) or "trials" not in s or "env_steps" not in s:
        raise ConfigError(f"sweep file {path}: 'search' must be a mapping with 'env_steps' and "
                          f"'trials' (allowed keys {sorted(SEARCH_KEYS)})")
    unknown = sorted(set(s) - SEARCH_KEYS)
    if unknown:
        raise ConfigError(f"sweep file {path}: unknown search keys {unknown}; allowed "
                          f"{sorted(SEARCH_KEYS)}")
    learned = sorted(set(spec["methods"]) - {"hrl_bc"})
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


def _executor_steps(spec: dict) -> int:
    """Environment control steps of one seed's executors, all k (demonstrations included)."""
    ex = spec["executors"]
    per = _sb3_rounded(ex["total_steps"], ex.get("args", {}), 8, 256)
    return len(ex["k"]) * (per + int(ex.get("args", {}).get("bc_steps", 0)))


def _args_for(spec: dict, method: str, preset: str, choice: dict | None) -> dict:
    """The method's arguments from the sweep file, overridden by the search's choice."""
    args = dict(spec["methods"][method].get("args") or {})
    if choice is not None:
        key = "hrl" if method == "hrl_bc" else method
        pick = choice.get(f"{key}/{preset}", choice.get(f"{key}/*"))
        if pick is None:
            raise ConfigError(f"search choice has no entry for {key} on {preset}")
        # the imitation variant trains with SB3's joint PPO: it takes hrl's learning rate only
        args.update({k: v for k, v in pick["args"].items()
                     if method != "hrl_bc" or k != "credit"})
    return args


def search_jobs(spec: dict, runs_dir: str | Path) -> list[Job]:
    """The search's trials (empty without a ``search`` section)."""
    from amot_mj.config import load_config

    if "search" not in spec:
        return []
    s, root = spec["search"], Path(runs_dir) / spec["name"]
    seed = int(s.get("seed", 0))
    sdir, budget = root / "search", int(s["env_steps"])
    ex_keys = [f"seed{seed}/executors/k{k}" for k in spec.get("executors", {}).get("k", [])]
    jobs = []
    for preset in s.get("presets", spec["presets"]):
        cfg = load_config(preset)
        steps = budget
        if "hrl" in s["trials"]:  # the hierarchy's trial budget, as SB3 rounds it, sets everyone's
            h_args = {**(spec["methods"]["hrl"].get("args") or {})}
            decisions = _sb3_rounded(budget // cfg.coordinator_period, h_args, 4, 128)
            steps = decisions * cfg.coordinator_period
        for method, trials in s["trials"].items():
            for t, over in enumerate(trials):
                args = {**(spec["methods"][method].get("args") or {}), **over}
                name = f"{method}_{preset}_t{t}"
                if method == "hrl":
                    jobs.append(Job(f"search/{name}", "train_coordinator.py",
                                    ["--preset", preset, "--executors",
                                     str(root / f"seed{seed}" / "executors"), "--runs-dir",
                                     str(sdir), "--run-name", name, "--total-steps",
                                     str(steps // cfg.coordinator_period), "--seed", str(seed),
                                     *_flag_args(args)],
                                    sdir / name, steps // cfg.coordinator_period, deps=ex_keys))
                else:
                    jobs.append(Job(f"search/{name}", "train_marl.py",
                                    ["--algo", method, "--preset", preset, "--runs-dir", str(sdir),
                                     "--run-name", name, "--total-steps", str(steps), "--seed",
                                     str(seed), *_flag_args(args)], sdir / name, steps))
    return jobs


def executor_jobs(spec: dict, runs_dir: str | Path) -> list[Job]:
    """Every seed's executors (empty without the hierarchy)."""
    if not {"hrl", "hrl_bc"} & set(spec["methods"]):
        return []
    jobs, root, ex = [], Path(runs_dir) / spec["name"], spec["executors"]
    seeds = list(spec["seeds"])
    if "search" in spec and int(spec["search"].get("seed", 0)) not in seeds:
        seeds.append(int(spec["search"].get("seed", 0)))
    for seed in seeds:
        sdir = root / f"seed{seed}"
        for k in ex["k"]:
            jobs.append(Job(f"seed{seed}/executors/k{k}", "train_executor.py",
                            ["--k", str(k), "--runs-dir", str(sdir), "--run-name", "executors",
                             "--total-steps", str(ex["total_steps"]), "--seed", str(seed),
                             *_flag_args(ex.get("args"))],
                            sdir / "executors" / f"k{k}", int(ex["total_steps"])))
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
                h_args = _args_for(spec, method, preset, choice)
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
                                 *_flag_args(_args_for(spec, algo, preset, choice))],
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
    if d["sweep"] != spec["name"] or d.get("trials") != spec["search"]["trials"]:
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
    for job in search_jobs(spec, runs_dir):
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
        pick = {"trial": best, "args": s["trials"][method][best], "val_vdm2c": vals[best]}
        choice[key if len(presets) > 1 else f"{method}/*"] = pick
    atomic_write_json(out / "scores.json", {"sweep": spec["name"], "val_episodes": n,
                                            "scores": scores})
    atomic_write_json(out / "choice.json", {"sweep": spec["name"], "trials": s["trials"],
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
