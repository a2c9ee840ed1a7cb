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
included, plus its coordinator's decisions times ``coordinator_period``). With a storage URI
(`amot_mj.cluster.Runs`, ``--storage``) the same layout lives there, and each task trains in
node-local scratch and uploads (`amot_mj.storage`).

`load_sweep` checks the whole file against a schema (`SweepSpec`) before anything runs: names
that become folders are plain names (`amot_mj.paths`), seeds, ``k`` and budgets are integers in
range, and every ``args`` key is an option of its training script that the sweep does not set
itself, with a value of that option's type (never a flag).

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
import sys
from dataclasses import dataclass, field
from pathlib import Path

import yaml

from amot_mj.errors import ConfigError, FileFormatError
from amot_mj.io import atomic_write_json, first_line, read_json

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
    per_step: int = 1  # environment control steps per counted step (a coordinator's period)

    def state(self) -> str:
        """'done', 'partial' (interrupted: resume it) or 'new'."""
        summary = self.run_dir / "summary.json"
        if summary.is_file():
            s = read_json(summary, "run summary", ("num_timesteps",))
            if s["num_timesteps"] >= self.total_steps:
                return "done"
        return "partial" if (self.run_dir / "config.json").is_file() else "new"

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


# ----------------------------------------------------------------------------- the schema

SCRIPT = {"hrl": "train_coordinator.py", "hrl_bc": "train_coordinator.py",
          "mappo": "train_marl.py", "mappo_bc": "train_marl.py", "maddpg": "train_marl.py",
          "executors": "train_executor.py"}
# the arguments a sweep sets itself: a sweep file's args never give them
RESERVED = {"train_executor.py": {"k", "run_name", "runs_dir", "total_steps", "seed"},
            "train_coordinator.py": {"preset", "executors", "run_name", "runs_dir",
                                     "total_steps", "seed"},
            "train_marl.py": {"algo", "preset", "run_name", "runs_dir", "total_steps", "seed"}}
RUN_CONTROL = {"resume", "progress", "stop_after"}  # the sweep's own, for every script
COUNTS = {"n_envs", "n_steps", "batch_size", "checkpoint_every", "eval_every", "eval_episodes",
          "hidden", "bc_epochs", "episode_steps", "num_worlds"}  # integer arguments >= 1
MAX_EPISODES = 100_000  # evaluation and validation episodes (the validation split's size)
MAX_TRIALS = 1000


def _is_int(v) -> bool:
    return isinstance(v, int) and not isinstance(v, bool)


def _script_fields(script: str) -> dict:
    """{argument: type hint} of a training script's ``Args`` dataclass."""
    import dataclasses
    import importlib
    import typing

    cls = importlib.import_module("amot_mj.commands." + script.removesuffix(".py")).Args
    hints = typing.get_type_hints(cls)
    return {f.name: hints[f.name] for f in dataclasses.fields(cls)}


def check_script_args(where: str, script: str, args, allow_reserved: bool = False) -> dict:
    """A sweep file's ``args`` for ``script``: a mapping of its known options (not those the
    sweep sets itself), each of the option's type and range; ConfigError naming the field."""
    import math
    import types
    import typing

    from amot_mj.cli import MAX_ENVS, MAX_TOTAL_STEPS

    if args is None:
        return {}
    if not isinstance(args, dict):
        raise ConfigError(f"{where} must be a mapping of {script} options, got {args!r}")
    fields = _script_fields(script)
    for name, value in args.items():
        at = f"{where}.{name}"
        if not isinstance(name, str) or name not in fields:
            raise ConfigError(f"{at}: {name!r} is not an option of {script}; known: "
                              f"{sorted(set(fields) - RESERVED[script] - RUN_CONTROL)}")
        if name in RUN_CONTROL or (name in RESERVED[script] and not allow_reserved):
            raise ConfigError(f"{at}: the sweep sets --{name.replace('_', '-')} itself; remove "
                              "it from args")
        hint = fields[name]
        if typing.get_origin(hint) in (typing.Union, types.UnionType):
            hint = next(a for a in typing.get_args(hint) if a is not type(None))
        if hint is bool:
            ok = isinstance(value, bool)
        elif hint is int:
            lo = 1 if name in COUNTS else 0
            hi = MAX_ENVS if name in ("n_envs", "num_worlds") else 4096 if name == "hidden" \
                else MAX_TOTAL_STEPS
            ok = _is_int(value) and lo <= value <= hi
            if not ok:
                raise ConfigError(f"{at} = {value!r} must be an integer in {lo}..{hi}")
        elif hint is float:
            ok = isinstance(value, (int, float)) and not isinstance(value, bool) and \
                math.isfinite(value)
        elif hint is str:
            ok = isinstance(value, str) and value.strip() != "" and not value.startswith("-")
        elif typing.get_origin(hint) in (list, tuple):
            ok = isinstance(value, list) and len(value) >= 1 and all(
                _is_int(x) and 1 <= x <= 1_000_000 for x in value)
        else:
            ok = False
        if not ok:
            kind = getattr(hint, "__name__", str(hint))
            raise ConfigError(f"{at} = {value!r} is not a valid {kind}"
                              + (" (a value never starts with '-')" if hint is str else
                                 " (a non-empty list of integers >= 1)"
                                 if typing.get_origin(hint) in (list, tuple) else ""))
    return args


def _keys(where: str, data, cls, required=()) -> dict:
    """``data`` is a mapping whose keys are fields of the dataclass ``cls``."""
    import dataclasses

    allowed = [f.name for f in dataclasses.fields(cls)]
    if not isinstance(data, dict):
        raise ConfigError(f"{where} must be a mapping with keys {allowed}, got {data!r}")
    unknown = sorted(map(str, set(data) - set(allowed)))
    missing = sorted(set(required) - set(data))
    if unknown or missing:
        raise ConfigError(f"{where}: unknown keys {unknown}, missing keys {missing}; "
                          f"allowed: {sorted(allowed)}")
    return data


def _int_in(where: str, v, lo: int, hi: int) -> int:
    if not _is_int(v) or not lo <= v <= hi:
        raise ConfigError(f"{where} = {v!r} must be an integer in {lo}..{hi}")
    return v


def _unique_list(where: str, v, check) -> list:
    if not isinstance(v, list) or not v:
        raise ConfigError(f"{where} must be a non-empty list, got {v!r}")
    for i, x in enumerate(v):
        check(f"{where}[{i}]", x)
    dup = sorted({repr(x) for x in v if v.count(x) > 1})
    if dup:
        raise ConfigError(f"{where} lists {', '.join(dup)} more than once")
    return v


@dataclass(frozen=True)
class ExecutorSpec:
    """``executors:`` the hierarchy's phase 1, shared by every preset of a seed."""

    k: list
    total_steps: int
    args: dict | None = None

    @classmethod
    def check(cls, where: str, data) -> ExecutorSpec:
        """The `ExecutorSpec` of the sweep file's mapping ``data`` at ``where``; ConfigError naming
        the bad key or value."""
        from amot_mj.cli import MAX_TOTAL_STEPS

        _keys(where, data, cls, ("k", "total_steps"))
        _unique_list(f"{where}.k", data["k"], lambda w, x: _int_in(w, x, 1, 8))
        _int_in(f"{where}.total_steps", data["total_steps"], 1, MAX_TOTAL_STEPS)
        check_script_args(f"{where}.args", "train_executor.py", data.get("args"))
        return cls(**data)


@dataclass(frozen=True)
class MethodSpec:
    """``methods.<m>:`` a learned method's budget and arguments."""

    total_steps: int | str
    args: dict | None = None

    @classmethod
    def check(cls, where: str, method: str, data) -> MethodSpec:
        """The `MethodSpec` of ``method`` from the sweep file's mapping ``data`` at ``where``
        (``total_steps`` an int or ``"match"``, the latter not for the hierarchy); ConfigError
        naming the bad key or value."""
        from amot_mj.cli import MAX_TOTAL_STEPS

        _keys(where, data, cls, ("total_steps",))
        steps = data["total_steps"]
        if steps == "match":
            if method in ("hrl", "hrl_bc"):
                raise ConfigError(f"{where}.total_steps: 'match' gives a baseline the "
                                  "hierarchy's steps; give the hierarchy its decisions")
        else:
            _int_in(f"{where}.total_steps", steps, 1, MAX_TOTAL_STEPS)
        check_script_args(f"{where}.args", SCRIPT[method], data.get("args"))
        return cls(**data)


@dataclass(frozen=True)
class EvaluateSpec:
    """``evaluate:`` the report's episodes per run (and per validation), their length."""

    episodes: int = 50
    val_episodes: int = 10
    episode_steps: int | None = None

    @classmethod
    def check(cls, where: str, data) -> EvaluateSpec:
        """The `EvaluateSpec` of the sweep file's mapping ``data`` at ``where``; ConfigError naming
        the bad key or value."""
        _keys(where, data, cls)
        for k in ("episodes", "val_episodes", "episode_steps"):
            if k in data:
                _int_in(f"{where}.{k}", data[k], 1, MAX_EPISODES)
        return cls(**data)


@dataclass(frozen=True)
class ValidationSpec:
    """``validation:`` every learned method's best-checkpoint cadence."""

    every: int = 50_000
    episodes: int = 10

    @classmethod
    def check(cls, where: str, data) -> ValidationSpec:
        """The `ValidationSpec` of the sweep file's mapping ``data`` at ``where`` (``every`` in
        control steps, ``episodes``, integers >= 1); ConfigError otherwise."""
        from amot_mj.cli import MAX_TOTAL_STEPS

        if not isinstance(data, dict) or set(data) - {"every", "episodes"} or not all(
                _is_int(data.get(k, 1)) and data.get(k, 1) >= 1 for k in data):
            raise ConfigError(f"{where} must be {{every: <control steps>, episodes: <n>}} with "
                              f"integers >= 1, got {data!r}")
        _int_in(f"{where}.every", data.get("every", 1), 1, MAX_TOTAL_STEPS)
        _int_in(f"{where}.episodes", data.get("episodes", 1), 1, MAX_EPISODES)
        return cls(**data)


@dataclass(frozen=True)
class SweepSpec:
    """A sweep file, as the schema checks it (see the module text for what each key means)."""

    name: str
    presets: list
    seeds: list
    methods: dict
    executors: ExecutorSpec | None = None
    evaluate: EvaluateSpec | None = None
    validation: ValidationSpec | None = None
    search: dict | None = None
    runs_dir: str | None = None  # accepted for older files; the command line's --runs decides

    @classmethod
    def check(cls, spec, path) -> SweepSpec:
        """Every field of a sweep file, before anything runs: ConfigError naming the field."""
        from amot_mj.paths import check_plain_name
        from amot_mj.seeds import MAX_TRAIN_SEED

        where = f"sweep file {path}"
        if not isinstance(spec, dict):
            raise ConfigError(f"{where} must hold a mapping")
        unknown = sorted(map(str, set(spec) - SWEEP_KEYS))
        missing = sorted({"name", "presets", "seeds", "methods"} - set(spec))
        if unknown or missing:
            raise ConfigError(f"{where}: unknown keys {unknown}, missing keys {missing}; "
                              f"allowed: {sorted(SWEEP_KEYS)}")
        check_plain_name(spec["name"], f"{where}: name")
        _unique_list(f"{where}: presets", spec["presets"],
                     lambda w, x: check_plain_name(x, f"{w}: preset"))
        from amot_mj.config import load_config

        for p in spec["presets"]:
            load_config(p)
        methods = spec["methods"]
        if not isinstance(methods, dict):
            raise ConfigError(f"{where}: methods must be a mapping of {METHODS}, got "
                              f"{methods!r}")
        bad = sorted(map(str, set(methods) - set(METHODS)))
        if bad:
            raise ConfigError(f"{where}: unknown method(s) {bad}; use {METHODS}")
        if not methods:
            raise ConfigError(f"{where}: methods is empty; name at least one of {METHODS}")
        _unique_list(f"{where}: seeds", spec["seeds"],
                     lambda w, x: _int_in(w, x, 0, MAX_TRAIN_SEED))
        if {"hrl", "hrl_bc"} & set(methods) and "executors" not in spec:
            raise ConfigError(f"{where}: methods hrl and hrl_bc need an 'executors' section")
        ex = ExecutorSpec.check(f"{where}: executors", spec["executors"]) \
            if "executors" in spec else None
        ms = {m: MethodSpec.check(f"{where}: methods.{m}", m, d) for m, d in methods.items()}
        for m, d in ms.items():
            if d.total_steps == "match" and "hrl" not in methods:
                raise ConfigError(f"{where}: methods.{m}.total_steps 'match' needs method hrl")
        if "mappo_bc" in methods and "executors" not in spec and \
                "bc_steps" not in (methods["mappo_bc"].get("args") or {}):
            raise ConfigError(f"{where}: mappo_bc needs args.bc_steps, or an 'executors' "
                              "section whose demonstration steps it matches")
        ev = EvaluateSpec.check(f"{where}: evaluate", spec["evaluate"]) \
            if "evaluate" in spec else None
        val = ValidationSpec.check(f"{where}: 'validation'", spec["validation"]) \
            if spec.get("validation") is not None else None
        if spec.get("runs_dir") is not None and not isinstance(spec["runs_dir"], str):
            raise ConfigError(f"{where}: runs_dir must be a folder name")
        return cls(spec["name"], spec["presets"], spec["seeds"], ms, ex, ev, val,
                   spec.get("search"), spec.get("runs_dir"))


def load_sweep(path: str | Path) -> dict:
    """Read a sweep file and check it in full against the schema (`SweepSpec`, the presets,
    the search) before anything runs; ConfigError naming what is wrong. Returns the mapping."""
    path = Path(path)
    if path.is_dir():
        raise ConfigError(f"sweep file {path} is a directory; give a sweep YAML file "
                          "(sweeps/*.yaml)")
    try:
        spec = yaml.safe_load(path.read_text())
    except FileNotFoundError:
        raise ConfigError(f"sweep file {path} does not exist") from None
    except (OSError, UnicodeDecodeError) as err:
        raise ConfigError(f"sweep file {path} cannot be read ({err})") from None
    except yaml.YAMLError as err:
        raise ConfigError(f"sweep file {path} is not valid YAML ({err})") from None
    except RecursionError:
        raise ConfigError(f"sweep file {path} is nested too deeply") from None
    SweepSpec.check(spec, path)
    if "search" in spec:
        _check_search(spec, path)
    return spec


def _check_search(spec: dict, path) -> None:
    from amot_mj.paths import check_plain_name
    from amot_mj.seeds import MAX_TRAIN_SEED

    s = spec["search"]
    if not isinstance(s, dict) or "trials" not in s:
        raise ConfigError(f"sweep file {path}: 'search' must be a mapping with 'trials' "
                          f"(allowed keys {sorted(SEARCH_KEYS)})")
    unknown = sorted(map(str, set(s) - SEARCH_KEYS))
    if unknown:
        raise ConfigError(f"sweep file {path}: unknown search keys {unknown}; allowed "
                          f"{sorted(SEARCH_KEYS)}")
    where = f"sweep file {path}: search"
    if "seed" in s:
        _int_in(f"{where}.seed", s["seed"], 0, MAX_TRAIN_SEED)
    if "sampler_seed" in s:
        _int_in(f"{where}.sampler_seed", s["sampler_seed"], 0, 2 ** 63 - 1)
    if "val_episodes" in s:
        _int_in(f"{where}.val_episodes", s["val_episodes"], 1, MAX_EPISODES)
    if "presets" in s:
        _unique_list(f"{where}.presets", s["presets"],
                     lambda w, x: check_plain_name(x, f"{w}: preset"))
    learned = sorted(set(spec["methods"]) - set(BASE))
    if isinstance(s["trials"], int) and not isinstance(s["trials"], bool):
        if s["trials"] < 1 or "space" not in s or "fraction" not in s or "env_steps" in s:
            raise ConfigError(f"sweep file {path}: a random search needs trials >= 1, 'space' "
                              "and 'fraction' (and no 'env_steps')")
        _int_in(f"{where}.trials", s["trials"], 1, MAX_TRIALS)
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
            _check_space_names(f"{where}.space.{m}", m, ranges)
        _check_bad_presets(spec, s, path)
        return
    if "env_steps" not in s:
        raise ConfigError(f"sweep file {path}: a search with listed trials needs 'env_steps'")
    from amot_mj.cli import MAX_TOTAL_STEPS

    _int_in(f"{where}.env_steps", s["env_steps"], 1, MAX_TOTAL_STEPS)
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
        for i, x in enumerate(t):
            check_script_args(f"{where}.trials.{m}[{i}]", SCRIPT[m], x)
    _check_bad_presets(spec, s, path)


def _check_bad_presets(spec: dict, s: dict, path) -> None:
    bad = sorted(set(s.get("presets", [])) - set(spec["presets"]))
    if bad:
        raise ConfigError(f"sweep file {path}: search presets {bad} are not presets of the sweep")


def _check_space_names(where: str, method: str, ranges: dict) -> None:
    """A search range names an option of the method's script that the sweep does not set."""
    script = SCRIPT[method]
    fields = _script_fields(script)
    for name in ranges:
        if name not in fields or name in RESERVED[script] | RUN_CONTROL:
            raise ConfigError(f"{where}.{name}: {name!r} is not an option of {script} a search "
                              f"may set; known: {sorted(set(fields) - RESERVED[script] - RUN_CONTROL)}")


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


def job_state(job: Job, runs) -> str:
    """'done', 'partial' or 'new', from where the run folders live (``runs``: a `Runs`, or a
    local folder): the stored ``summary.json`` with the full budget, else ``config.json``."""
    from amot_mj.cluster import Runs

    runs = Runs.coerce(runs)
    if runs.direct:
        return job.state()
    store, rel = runs.store(), runs.rel(job.run_dir)
    if store.is_file(f"{rel}/summary.json"):
        s = store.read_json(f"{rel}/summary.json", "run summary", ("num_timesteps",))
        if s["num_timesteps"] >= job.total_steps:
            return "done"
    return "partial" if store.is_file(f"{rel}/config.json") else "new"


def run_sweep(spec: dict, runs_dir, address: str | None = None,
              max_parallel: int | None = None, log=print,
              results_dir: str | Path | None = None) -> dict:
    """Run every unfinished training of ``spec`` on Ray; returns {job key: state before}.

    ``runs_dir``: a local folder, or a `amot_mj.cluster.Runs` (a ``--storage`` URI). With a
    search: the executors and the trials first, then the trials' validation scores and the
    choice (`choose`, written under ``<results_dir>/search/``), then the main trainings.
    """
    from amot_mj.cluster import Runs, ray_session

    runs = Runs.coerce(runs_dir)
    root = runs.plan_root()
    results_dir = Path(results_dir or f"results/{spec['name']}")
    stage1 = executor_jobs(spec, root) + search_jobs(spec, root)
    choice = read_choice(spec, results_dir)
    main = plan(spec, root, choice) if ("search" not in spec or choice) else []
    known = {j.key: j for j in stage1 + main}
    before = {k: job_state(j, runs) for k, j in known.items()}
    todo = [j for j in known.values() if before[j.key] != "done"]
    log(f"sweep {spec['name']}: {len(known)} trainings"
        f"{'' if main or 'search' not in spec else ' before the search choice'}, "
        f"{len(known) - len(todo)} done, {sum(before[j.key] == 'partial' for j in todo)} to "
        f"resume, {sum(before[j.key] == 'new' for j in todo)} new"
        + ("" if runs.direct else f" (storage {runs.storage})"))
    if not todo and (main or "search" not in spec):
        return before
    with ray_session(runs, address, max_parallel):
        state = dict(before)
        if "search" in spec and not main:
            _run_jobs(spec, [j for j in stage1 if state[j.key] != "done"], stage1, log, runs,
                      state)
            choice = choose(spec, runs, results_dir, log)
            main = plan(spec, root, choice)
            for j in main:
                before.setdefault(j.key, job_state(j, runs))
                state.setdefault(j.key, before[j.key])
        every = stage1 + [j for j in main if j.key not in {x.key for x in stage1}]
        _run_jobs(spec, [j for j in every if state[j.key] != "done"], every, log, runs, state)
    return before


def _rates(jobs: list[Job], runs, state: dict) -> dict:
    """{script: steps per wall second} of the finished trainings' recorded wall times."""
    steps, wall = {}, {}
    store = runs.store()
    for j in jobs:
        if state.get(j.key) != "done":
            continue
        try:
            s = store.read_json(f"{runs.rel(j.run_dir)}/summary.json", "run summary")
        except (FileFormatError, OSError):
            continue
        if isinstance(s.get("wall_s"), (int, float)) and s["wall_s"] > 0 and \
                isinstance(s.get("num_timesteps"), (int, float)):
            steps[j.script] = steps.get(j.script, 0) + s["num_timesteps"]
            wall[j.script] = wall.get(j.script, 0) + s["wall_s"]
    return {k: steps[k] / wall[k] for k in steps}


def _run_jobs(spec: dict, todo: list[Job], jobs: list[Job], log, runs=None,
              state: dict | None = None) -> None:
    """Run ``todo`` as Ray tasks, each once the jobs it depends on are done, with a live line of
    progress. A training's user error (exit 2) is not retried: its log tail is shown and the
    sweep stops; one whose node died is retried by Ray and resumes."""
    import ray

    from amot_mj import cluster

    runs = cluster.Runs.coerce(runs if runs is not None else Path("."))
    state = state if state is not None else {j.key: job_state(j, runs) for j in jobs}
    by_key = {j.key: j for j in jobs}
    task = ray.remote(num_cpus=1, max_retries=cluster.MAX_RETRIES)(cluster.train_task)
    board = cluster.make_board()
    status = cluster.Status(log)
    rates, cores = _rates(jobs, runs, state), cluster.slots()
    refs: dict[str, object] = {}
    pending = list(todo)
    try:
        while pending or refs:
            ready = [j for j in pending if all(state.get(d) == "done" for d in j.deps)]
            for j in ready:
                pending.remove(j)
                deps = tuple(runs.rel(by_key[d].run_dir) for d in j.deps)
                ex = j.args[j.args.index("--executors") + 1] if "--executors" in j.args else None
                refs[j.key] = task.remote(j, runs, board, deps,
                                          None if ex is None else runs.rel(ex))
                status.say(f"  queued {j.key} ({state[j.key]})")
            if not refs:
                blocked = [j.key for j in pending]
                raise FileFormatError(f"sweep {spec['name']}: jobs {blocked} wait on trainings "
                                      "that failed; see their logs")
            done, _ = ray.wait(list(refs.values()), num_returns=1, timeout=2.0)
            try:
                rows = ray.get(board.snapshot.remote(), timeout=10)
            except (ray.exceptions.RayError, TimeoutError):
                rows = {}
            # a submitted task runs once it told the board; until then Ray holds it queued
            running = {k: (by_key[k], rows[k]) for k in refs if k in rows}
            waiting = pending + [by_key[k] for k in refs if k not in rows]
            status.show(cluster.status_line(sum(v == "done" for v in state.values()), running,
                                            waiting, rates, cores))
            if not done:
                continue
            key = next(k for k, r in refs.items() if r == done[0])
            job = by_key[key]
            where = runs.where(job.run_dir.parent / "logs" / (job.run_dir.name + ".log"))
            try:
                res = cluster.get(refs.pop(key))
            except ray.exceptions.RayError as err:
                raise FileFormatError(f"training {key} failed on Ray after "
                                      f"{cluster.MAX_RETRIES} retries ({type(err).__name__}: "
                                      f"{first_line(err)}); see {where}; a "
                                      "rerun resumes it") from None
            if res["rc"] != 0:
                status.close()
                log(f"  {key}: the last lines of its log ({where}):")
                for line in res["tail"].splitlines():
                    log(f"    | {line}")
                if res["rc"] == cluster.USER_ERROR:
                    raise FileFormatError(f"training {key} stopped on a user error (exit 2, not "
                                          f"retried): {_last_error(res['tail'])}; fix the sweep "
                                          f"file, see {where}")
                raise FileFormatError(f"training {key} failed (exit {res['rc']}); see {where}")
            state[key] = job_state(job, runs)
            if state[key] != "done":
                raise FileFormatError(f"training {key} ended without its summary of "
                                      f"{job.total_steps} steps; see {where}")
            if res.get("wall_s") and res.get("steps"):
                r = rates.get(job.script)
                rates[job.script] = res["steps"] / res["wall_s"] if r is None else \
                    0.5 * (r + res["steps"] / res["wall_s"])
            status.say(f"  finished {key}")
    finally:
        status.close()


def _last_error(tail: str) -> str:
    lines = [x for x in tail.splitlines() if x.startswith("error:")]
    return lines[-1][len("error:"):].strip() if lines else "see its log"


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


def choose(spec: dict, runs_dir, results_dir: str | Path, log=print) -> dict:
    """Score every trial on validation seeds (cached per trial; the missing ones as Ray tasks,
    one CPU each), pick each method's best, and write ``<results>/search/scores.json`` and
    ``choice.json``. Returns the choice."""
    from amot_mj.cluster import Runs, evaluate_all

    runs = Runs.coerce(runs_dir)
    s, out = spec["search"], Path(results_dir) / "search"
    n = int(s.get("val_episodes", 10))
    presets = s.get("presets", spec["presets"])
    scores, choice = {}, {}
    trials = draw_trials(s)
    jobs = search_jobs(spec, runs.plan_root())
    by_key = {j.key: j for j in executor_jobs(spec, runs.plan_root()) + jobs}
    cells, todo = [], []
    for job in jobs:
        if "/executors/" in job.key:
            continue
        name = job.run_dir.name
        method, preset, _ = name.rsplit("_", 2)  # <method>_<preset>_t<trial>
        f = out / f"{name}.json"
        cells.append((method, preset, f))
        if not (f.is_file() and read_json(f, "trial score", ("episodes",))["episodes"] == n):
            ex = by_key[job.deps[0]].run_dir.parent if job.deps else None
            todo.append((f, {"method": method, "preset": preset, "episodes": n,
                             "split": "validation", "episode_steps": None,
                             "run": str(job.run_dir) if runs.direct else runs.rel(job.run_dir),
                             "executors": None if ex is None else runs.rel(ex)}))
    for f, _ in todo:
        log(f"  scoring {f.stem} on {n} validation episodes")
    for (f, _), r in zip(todo, evaluate_all([i for _, i in todo], runs, log, "trial scores"),
                         strict=True):
        atomic_write_json(f, r)
    for method, preset, f in cells:
        r = read_json(f, "trial score", ("vdm2c",))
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


def write_manifest(spec: dict, runs_dir, out: str | Path,
                   results_dir: str | Path | None = None) -> Path:
    """What the sweep trained, with each run's budget and wall time (for the README)."""
    from amot_mj.cluster import Runs

    runs = Runs.coerce(runs_dir)
    root = runs.plan_root()
    store = runs.store()
    rows = []
    choice = read_choice(spec, results_dir or Path(out).parent)
    jobs = executor_jobs(spec, root) + search_jobs(spec, root)
    if "search" not in spec or choice is not None:
        jobs += [j for j in plan(spec, root, choice) if j.key not in {x.key for x in jobs}]
    for j in jobs:
        rel = f"{runs.rel(j.run_dir)}/summary.json"
        summary = json.loads(store.read_bytes(rel)) if store.is_file(rel) else {}
        rows.append({"key": j.key, "run_dir": runs.where(j.run_dir), "total_steps": j.total_steps,
                     "state": job_state(j, runs), "wall_s": summary.get("wall_s"),
                     "env_steps": summary.get("env_steps")})
    return atomic_write_json(out, {"sweep": spec["name"], "runs": rows})
