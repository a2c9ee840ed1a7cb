"""A sweep's trainings as jobs: `Job`, the budgets, and the plans (`executor_jobs`,
`search_jobs`, `plan`) with each job's state (`job_state`)."""

from __future__ import annotations

import sys
from dataclasses import dataclass, field
from pathlib import Path

from amot_mj.errors import ConfigError
from amot_mj.io import read_json
from amot_mj.sweep.load import draw_trials
from amot_mj.sweep.schema import BASE

ROOT = Path(__file__).resolve().parents[2]
SCRIPTS = ROOT / "scripts"


@dataclass
class Job:
    """One training: a script, its arguments, where it writes, and its budget."""

    key: str  # e.g. "seed0/executors/k1", "seed0/mappo_n4m5"
    script: str
    args: list[str]
    run_dir: Path
    total_steps: int
    deps: list[str] = field(default_factory=list)
    per_step: int = 1  # environment control steps per counted step (a coordinator's period)

    @property
    def kind(self) -> str:
        """What runs at one speed: the script, its ``--algo`` and whether it imitates first
        (``train_marl.py:maddpg``, ``train_coordinator.py+bc``); the sweep's recorded rates and
        its ETA are per kind."""
        algo = f":{self.args[self.args.index('--algo') + 1]}" if "--algo" in self.args[:-1] else ""
        bc = "+bc" if any(a in ("--bc-steps", "--bc-decisions") for a in self.args) else ""
        return f"{self.script}{algo}{bc}"

    def state(self) -> str:
        """'done', 'partial' (interrupted: resume it) or 'new'."""
        return _state(lambda name: (self.run_dir / name).is_file(),
                      lambda: read_json(self.run_dir / "summary.json", "run summary",
                                        ("num_timesteps",)), self.total_steps)

    def command(self) -> list[str]:
        """The command line that runs the job (``--resume`` when it is partial, no progress bar)."""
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
                                    sdir / name, h_total, deps=ex_keys, per_step=period))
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
                                sdir / run_name, int(h["total_steps"]), deps=list(ex_keys),
                                per_step=cfg.coordinator_period))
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


def summary_done(summary: dict, total_steps: int) -> bool:
    """Whether a run's ``summary.json`` content records its whole budget of ``total_steps``."""
    n = summary.get("num_timesteps")
    return isinstance(n, (int, float)) and not isinstance(n, bool) and n >= total_steps


def job_state(job: Job, runs) -> str:
    """'done', 'partial' or 'new', from where the run folders live (``runs``: a `Runs`, or a
    local folder): the stored ``summary.json`` with the full budget, else ``config.json``."""
    from amot_mj.cluster import Runs

    runs = Runs.coerce(runs)
    if runs.direct:
        return job.state()
    store, rel = runs.store(), runs.rel(job.run_dir)
    return _state(lambda name: store.is_file(f"{rel}/{name}"),
                  lambda: store.read_json(f"{rel}/summary.json", "run summary",
                                          ("num_timesteps",)), job.total_steps)


def _state(is_file, read_summary, total_steps: int) -> str:
    """'done' when the run folder's ``summary.json`` (``read_summary()``) records the whole
    budget, else 'partial' when it has a ``config.json``, else 'new' (``is_file(name)``: whether
    the folder holds that file)."""
    if is_file("summary.json") and summary_done(read_summary(), total_steps):
        return "done"
    return "partial" if is_file("config.json") else "new"
