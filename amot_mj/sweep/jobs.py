"""A sweep's trainings as jobs: `Job` (a trainer and its settings), the budgets, and the plans
(`executor_jobs`, `plan`; the search's in `amot_mj.sweep.trials`) with each job's state
(`job_state`)."""

from __future__ import annotations

import dataclasses
import types
import typing
from dataclasses import dataclass, field
from pathlib import Path

from amot_mj.errors import ConfigError, UsageError
from amot_mj.io import read_json
from amot_mj.sweep.schema import BASE, ExecutorSpec, SweepSpec


@dataclass
class Job:
    """One training: its trainer (executor, coordinator or marl, `amot_mj.trainers.TRAINERS`)
    and the settings it runs with, where it writes, and its budget."""

    key: str  # e.g. "seed0/executors/k1", "seed0/mappo_n4m5"
    trainer: str
    settings: typing.Any  # the trainer's settings dataclass (`amot_mj.train.settings`)
    run_dir: Path
    total_steps: int
    deps: list[str] = field(default_factory=list)
    per_step: int = 1  # environment control steps per counted step (a coordinator's period)
    budget: int | None = None  # a main method's whole control steps (a hierarchy's executors'
    # too, demonstrations included): what the marl-eval export counts (`plan` sets it)
    method: str | None = None  # the sweep's method a main run or a trial trains (`plan` sets it)
    trial: dict | None = None  # a search trial's or a confirmation's own record
    # (`amot_mj.sweep.trials`): its phase, method, preset, seed, trial index and arguments

    @property
    def kind(self) -> str:
        """What runs at one speed: the trainer, its algorithm and whether it imitates first
        (``marl:maddpg``, ``coordinator+bc``, ``executor:ppo``); the sweep's recorded rates and
        its ETA are per kind."""
        s = self.settings
        algo = f":{s.algo}" if getattr(s, "algo", None) else ""
        bc = "+bc" if getattr(s, "bc_steps", 0) or getattr(s, "bc_decisions", 0) else ""
        return f"{self.trainer}{algo}{bc}"

    @property
    def executors(self) -> str | None:
        """The executors folder a coordinator trains over (None for the other trainers)."""
        return self.settings.executors if self.trainer == "coordinator" else None

    def state(self) -> str:
        """The job's state from its local run folder.

        Returns:
            ``"done"`` (its ``summary.json`` records the whole budget), ``"partial"``
            (interrupted: it has a ``config.json``; resume it) or ``"new"``.
        """
        return _state(lambda name: (self.run_dir / name).is_file(),
                      lambda: read_json(self.run_dir / "summary.json", "run summary",
                                        ("num_timesteps",)), self.total_steps)

    def to_run(self, resume: bool | None = None, **changes):
        """The settings to train with.

        Args:
            resume: Whether to resume the run folder; None: whether `state` is
                ``"partial"``.
            **changes: Further settings to replace (for example other folders, as a task
                training in scratch gives them).

        Returns:
            A copy of the job's settings dataclass with ``resume``, ``progress=False`` (no
            progress bar) and ``changes``.
        """
        resume = self.state() == "partial" if resume is None else resume
        return dataclasses.replace(self.settings, resume=resume, progress=False, **changes)


def _coerce(hint, value):
    """A sweep file's value as the command line would parse it: an integer for a float
    setting becomes a float."""
    if typing.get_origin(hint) in (typing.Union, types.UnionType):
        hint = next(a for a in typing.get_args(hint) if a is not type(None))
    if hint is float and isinstance(value, int) and not isinstance(value, bool):
        return float(value)
    return list(value) if isinstance(value, tuple) else value


def make_settings(trainer: str, fixed: dict, args: dict | None, where: str,
                  check: bool = True):
    """A sweep training's settings, built through the trainer's settings dataclass and checked
    (``check()``, the command line's rules).

    Args:
        trainer: ``"executor"``, ``"coordinator"`` or ``"marl"`` (`amot_mj.trainers.TRAINERS`).
        fixed: The values the sweep sets itself ({setting: value}: folders, budget, seed).
        args: The sweep file's ``args`` for the training (None: none); an integer given for a
            float setting becomes a float.
        where: The training, as messages name it (a job key such as ``"seed0/mappo_n4m5"``).
        check: Whether to run the settings' ``check()``; False builds them unchecked.

    Returns:
        The trainer's settings dataclass (what its ``check()`` returns where checked).

    Raises:
        ConfigError: Naming ``where`` and what is wrong: a setting the trainer lacks, one that
            the sweep sets itself, or a value the settings' ``check()`` refuses.
    """
    from amot_mj.sweep.schema import describe
    from amot_mj.trainers import TRAINERS

    cls = TRAINERS[trainer][0]
    args = dict(args or {})
    hints = typing.get_type_hints(cls)
    unknown = sorted(map(str, set(args) - set(hints)))
    if unknown:
        raise ConfigError(f"sweep training {where}: {unknown} are not settings of "
                          f"{describe(trainer)}; known: {sorted(hints)}")
    both = sorted(set(fixed) & set(args))
    if both:
        raise ConfigError(f"sweep training {where}: the sweep sets {both} itself; remove them "
                          "from args")
    settings = cls(**{k: _coerce(hints[k], v) for k, v in {**fixed, **args}.items()})
    if not check:
        return settings
    try:
        return settings.check()
    except UsageError as err:
        raise ConfigError(f"sweep training {where}: {err}") from None


def _executor_steps(spec: SweepSpec, fraction: float = 1.0) -> int:
    """Environment control steps of one seed's executors, all k (demonstrations included), at
    ``fraction`` of their budget (a search trial's executors)."""
    ex = _executors_at(spec.executors, fraction)
    s = make_settings("executor", {}, ex.args, "executors", check=False)
    return len(ex.k) * (_sb3_rounded(ex.total_steps, s) + s.bc_steps)


def _executors_at(ex: ExecutorSpec, fraction: float) -> ExecutorSpec:
    """The executor section at ``fraction`` of its budget (PPO and demonstration steps, and the
    evaluation / checkpoint intervals with them)."""
    if fraction == 1.0:
        return ex
    args = dict(ex.args)
    for k in ("bc_steps", "eval_every", "checkpoint_every"):
        if k in args:
            args[k] = max(1, int(round(args[k] * fraction)))
    return dataclasses.replace(ex, total_steps=max(1, int(round(ex.total_steps * fraction))),
                               args=args)


def demonstration_steps(spec: SweepSpec) -> int:
    """The hierarchy's executors' demonstration control steps (every k), which ``mappo_bc``
    gets too unless its args set ``bc_steps``.

    Args:
        spec: The sweep.

    Returns:
        The number of k times the executors' ``args.bc_steps`` (0 without an ``executors``
        section or without ``bc_steps``).
    """
    ex = spec.executors
    return 0 if ex is None else len(ex.k) * int(ex.args.get("bc_steps", 0))


def _validation_args(spec: SweepSpec, method: str, period: int) -> dict:
    """The sweep's best-checkpoint cadence as the method's settings."""
    v = spec.validation
    if v is None:
        return {}
    return {"eval_every": max(1, v.every // period) if method in ("hrl", "hrl_bc") else v.every,
            "eval_episodes": v.episodes}


def _args_for(spec: SweepSpec, method: str, preset: str, choice: dict | None) -> dict:
    """The method's arguments from the sweep file, overridden by the search's choice."""
    args = dict(spec.methods[method].args)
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


def _main_steps(spec: SweepSpec, method: str, preset: str) -> int:
    steps = spec.methods[method].total_steps
    if steps == "match":
        raise ConfigError(f"search: {method}'s budget is 'match', which needs the hierarchy's "
                          "trials in the search")
    return int(steps)


def _executor_jobs_in(spec: SweepSpec, sdir: Path, seed: int, prefix: str, fraction: float = 1.0,
                      name: str = "executors"):
    ex = _executors_at(spec.executors, fraction)
    args = dict(ex.args)
    if spec.protocol >= 2:  # every checkpoint check of the sweep on the same validation episodes
        args.setdefault("eval_episodes", spec.validation.episodes)
    jobs = []
    for k in ex.k:
        key = f"{prefix}/{name}/k{k}"
        fixed = {"k": [k], "runs_dir": str(sdir), "run_name": name,
                 "total_steps": int(ex.total_steps), "seed": seed}
        jobs.append(Job(key, "executor", make_settings("executor", fixed, args, key),
                        sdir / name / f"k{k}", int(ex.total_steps)))
    return jobs


def executor_jobs(spec: SweepSpec, runs_dir: str | Path) -> list[Job]:
    """Every seed's executors (empty without the hierarchy).

    Args:
        spec: The sweep.
        runs_dir: The local root of the run folders; seed s's executors train in
            ``<runs_dir>/<sweep>/seed<s>/executors/k<k>``.

    Returns:
        One job per (seed, k), keyed ``seed<s>/executors/k<k>``; also for the seeds of listed
        search trials and of the confirmation (which train over full-budget executors) where
        they are not seeds of the sweep.
    """
    from amot_mj.sweep.search_spec import confirm_of, search_seeds

    if not {"hrl", "hrl_bc"} & set(spec.methods):
        return []
    jobs, root = [], Path(runs_dir) / spec.name
    seeds = list(spec.seeds)
    s = spec.search
    extra = [] if s is None else (search_seeds(s) if "fraction" not in s else []) + (
        [confirm_of(spec)["seed"]] if "confirm" in s and "hrl" in spec.methods else [])
    seeds += [x for i, x in enumerate(extra) if x not in seeds and x not in extra[:i]]
    for seed in seeds:
        jobs += _executor_jobs_in(spec, root / f"seed{seed}", seed, f"seed{seed}")
    return jobs


def plan(spec: SweepSpec, runs_dir: str | Path, choice: dict | None = None) -> list[Job]:
    """Every main training of the sweep (executors first), in an order where each job follows
    its dependencies.

    Args:
        spec: The sweep.
        runs_dir: The local root of the run folders (``<runs_dir>/<sweep>/seed<s>/...``).
        choice: The search's choice (what `choose` returned: {``"<method>/<preset>"`` or
            ``"<method>/*"``: {``"args"``: ...}}), which overrides each method's arguments;
            required with a ``search`` section, None without one.

    Returns:
        The jobs: every seed's executors, then per seed and preset the coordinators (``hrl``,
        ``hrl_bc``) and the MARL runs, each with its ``budget`` in control steps.

    Raises:
        ConfigError: A search without ``choice``, a choice lacking a method or preset, a
            ``"match"`` budget without ``hrl``, or settings `make_settings` refuses.
    """
    from amot_mj.config import load_config

    if spec.search is not None and choice is None:
        raise ConfigError(f"sweep {spec.name} has a search: plan its main trainings with the "
                          "search's choice (run the sweep, or read <results>/search/choice.json)")
    root = Path(runs_dir) / spec.name
    methods = spec.methods
    jobs: list[Job] = [j for j in executor_jobs(spec, runs_dir)
                       if int(j.key.split("/")[0][4:]) in spec.seeds]
    for seed in spec.seeds:
        sdir = root / f"seed{seed}"
        ex_keys = [j.key for j in jobs if j.key.startswith(f"seed{seed}/executors/")]
        ex_steps = _executor_steps(spec) if ex_keys else 0
        for preset in spec.presets:
            cfg = load_config(preset)
            hrl_steps = None
            for method, run_name in (("hrl", f"coordinator_{preset}"),
                                     ("hrl_bc", f"coordinator_bc_{preset}")):
                if method not in methods:
                    continue
                h = methods[method]
                h_args = {**_validation_args(spec, method, cfg.coordinator_period),
                          **_args_for(spec, method, preset, choice)}
                key = f"seed{seed}/{run_name}"
                fixed = {"preset": preset, "executors": str(sdir / "executors"),
                         "runs_dir": str(sdir), "run_name": run_name,
                         "total_steps": int(h.total_steps), "seed": seed}
                settings = make_settings("coordinator", fixed, h_args, key)
                decisions = _sb3_rounded(h.total_steps, settings) + settings.bc_decisions
                steps = ex_steps + decisions * cfg.coordinator_period
                if method == "hrl":
                    hrl_steps = steps
                jobs.append(Job(key, "coordinator", settings, sdir / run_name,
                                int(h.total_steps), deps=list(ex_keys),
                                per_step=cfg.coordinator_period, budget=steps, method=method))
            for method in ("mappo", "mappo_bc", "maddpg"):
                if method not in methods:
                    continue
                m = methods[method]
                steps = m.total_steps
                if steps == "match":
                    if hrl_steps is None:
                        raise ConfigError(f"{method}: total_steps 'match' needs method hrl")
                    steps = hrl_steps
                args = {**_validation_args(spec, method, 1),
                        **_args_for(spec, method, preset, choice)}
                key = f"seed{seed}/{method}_{preset}"
                fixed = {"algo": BASE.get(method, method), "preset": preset,
                         "runs_dir": str(sdir), "run_name": f"{method}_{preset}",
                         "total_steps": int(steps), "seed": seed}
                jobs.append(Job(key, "marl", make_settings("marl", fixed, args, key),
                                sdir / f"{method}_{preset}", int(steps), budget=int(steps),
                                method=method))
    return jobs


def _sb3_rounded(total: int, settings) -> int:
    """SB3 PPO collects whole rollouts: the steps a run with ``settings`` (an executor's or a
    coordinator's) really takes for a budget of ``total``: its ``n_envs`` copies times its
    ``n_steps`` (the executors: SB3's rollout, `amot_mj.train.settings.SB3_N_STEPS`)."""
    from amot_mj.train.settings import SB3_N_STEPS

    per = settings.n_envs * getattr(settings, "n_steps", SB3_N_STEPS)
    return -(-int(total) // per) * per


def summary_done(summary: dict, total_steps: int) -> bool:
    """Whether a run's ``summary.json`` content records its whole budget of ``total_steps``."""
    n = summary.get("num_timesteps")
    return isinstance(n, (int, float)) and not isinstance(n, bool) and n >= total_steps


def job_state(job: Job, runs) -> str:
    """A job's state, from where the run folders live.

    Args:
        job: The training.
        runs: Where the run folders live: a `amot_mj.cluster.Runs` (a storage URI), or a
            local folder.

    Returns:
        ``"done"`` (the stored ``summary.json`` records the full budget), ``"partial"`` (the
        folder holds a ``config.json``) or ``"new"``.
    """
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
