"""A sweep file's schema: the sections (`SweepSpec` and its parts), with the checks of every
trainer setting a sweep file gives from `amot_mj.sweep.trainer_args`; what each key means is in
`amot_mj.sweep`."""

from __future__ import annotations

from dataclasses import dataclass, field

from amot_mj.errors import ConfigError
from amot_mj.sweep.trainer_args import (  # noqa: F401  (read from here too)
    COUNTS,
    FLOAT_RANGES,
    POSITIVE,
    RESERVED,
    RUN_CONTROL,
    TRAINER,
    _is_int,
    check_trainer_args,
    describe,
    trainer_fields,
)
from amot_mj.text import noun_for

METHODS = ("hrl", "hrl_bc", "mappo", "mappo_bc", "maddpg")  # *_bc: imitation, then RL
BASE = {"hrl_bc": "hrl", "mappo_bc": "mappo"}  # a variant takes its base method's search choice
SWEEP_KEYS = {"name", "presets", "seeds", "executors", "methods", "evaluate", "runs_dir", "search",
              "validation", "protocol", "table"}
SEARCH_KEYS = {"presets", "seed", "seeds", "env_steps", "val_episodes", "trials", "fraction",
               "space", "sampler_seed", "confirm"}
DISTRIBUTIONS = ("log", "uniform", "choice", "horizon", "times")
MAX_EPISODES = 100_000  # evaluation and validation episodes (the validation split's size)
MAX_TRIALS = 1000


# ----------------------------------------------------------------------------- the schema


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
    args: dict = field(default_factory=dict)  # the executor trainer's settings

    @classmethod
    def check(cls, where: str, data) -> ExecutorSpec:
        """The `ExecutorSpec` of the sweep file's ``executors`` section.

        Args:
            where: Where the section sits (``"sweep file x.yaml: executors"``), the prefix of
                every message.
            data: The section's mapping: ``k`` (a list of distinct integers in 1..10),
                ``total_steps`` and optional ``args`` (executor trainer settings).

        Returns:
            The checked section, its ``args`` copied ({} when absent).

        Raises:
            ConfigError: Naming the bad key or value.
        """
        from amot_mj.cli import MAX_TOTAL_STEPS
        from amot_mj.seeds import MAX_EXECUTOR_K

        _keys(where, data, cls, ("k", "total_steps"))
        _unique_list(f"{where}.k", data["k"], lambda w, x: _int_in(w, x, 1, MAX_EXECUTOR_K))
        _int_in(f"{where}.total_steps", data["total_steps"], 1, MAX_TOTAL_STEPS)
        check_trainer_args(f"{where}.args", "executor", data.get("args"))
        return cls(data["k"], data["total_steps"], dict(data.get("args") or {}))


@dataclass(frozen=True)
class MethodSpec:
    """``methods.<m>:`` a learned method's budget and arguments."""

    total_steps: int | str  # an integer, or "match" (a baseline: the hierarchy's steps)
    args: dict = field(default_factory=dict)  # the method's trainer's settings

    @classmethod
    def check(cls, where: str, method: str, data) -> MethodSpec:
        """The `MethodSpec` of ``method`` from the sweep file's ``methods.<method>`` section.

        Args:
            where: Where the section sits (``"sweep file x.yaml: methods.mappo"``), the prefix
                of every message.
            method: The method's name, one of `METHODS`; sets the trainer whose settings
                ``args`` may give, and whether ``"match"`` is allowed.
            data: The section's mapping: ``total_steps`` (an integer, or ``"match"``, the
                latter not for ``hrl`` and ``hrl_bc``) and optional ``args``.

        Returns:
            The checked section, its ``args`` copied ({} when absent).

        Raises:
            ConfigError: Naming the bad key or value.
        """
        from amot_mj.cli import MAX_TOTAL_STEPS

        _keys(where, data, cls, ("total_steps",))
        steps = data["total_steps"]
        if steps == "match":
            if method in ("hrl", "hrl_bc"):
                raise ConfigError(f"{where}.total_steps: 'match' gives a baseline the "
                                  "hierarchy's steps; give the hierarchy its decisions")
        else:
            _int_in(f"{where}.total_steps", steps, 1, MAX_TOTAL_STEPS)
        check_trainer_args(f"{where}.args", TRAINER[method], data.get("args"))
        return cls(steps, dict(data.get("args") or {}))


@dataclass(frozen=True)
class EvaluateSpec:
    """``evaluate:`` the report's episodes per run (and per validation), their length."""

    episodes: int = 50
    val_episodes: int = 10
    episode_steps: int | None = None

    @classmethod
    def check(cls, where: str, data) -> EvaluateSpec:
        """The `EvaluateSpec` of the sweep file's ``evaluate`` section.

        Args:
            where: Where the section sits (``"sweep file x.yaml: evaluate"``), the prefix of
                every message.
            data: The section's mapping: any of ``episodes``, ``val_episodes`` and
                ``episode_steps``, integers in 1..`MAX_EPISODES`; the missing ones take their
                defaults.

        Returns:
            The checked section.

        Raises:
            ConfigError: Naming the bad key or value.
        """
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
        """The `ValidationSpec` of the sweep file's ``validation`` section.

        Args:
            where: Where the section sits, the prefix of every message.
            data: The section's mapping: ``every`` (environment control steps between checks)
                and ``episodes`` (validation episodes per check), integers >= 1; the missing
                ones take their defaults.

        Returns:
            The checked section.

        Raises:
            ConfigError: ``data`` is not such a mapping, or a value is out of range.
        """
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
    """A sweep file, as the schema checks it (see `amot_mj.sweep` for what each key means):
    what `amot_mj.sweep.load_sweep` returns and every part of a sweep reads."""

    name: str
    presets: list[str]
    seeds: list[int]
    methods: dict[str, MethodSpec]
    executors: ExecutorSpec | None = None
    evaluate: EvaluateSpec | None = None
    validation: ValidationSpec | None = None
    search: dict | None = None  # the search section, checked (`amot_mj.sweep.load`)
    runs_dir: str | None = None  # always None: refused in a file (the command line's --runs)
    protocol: int = 1  # `amot_mj.sweep.protocol`: 1 (Table I v1's), 2 or 3
    table: object = None  # `amot_mj.sweep.table_spec.TableSpec`: the generalists' table; or None

    @classmethod
    def check(cls, spec, path) -> SweepSpec:
        """Every field of a sweep file, before anything runs.

        Args:
            spec: The sweep file's content as parsed from YAML (a mapping with ``name``,
                ``presets``, ``seeds``, ``methods`` and the optional sections).
            path: The sweep file, named in every message.

        Returns:
            The typed sweep; under protocol 2 its ``evaluate.val_episodes`` and
            ``validation.episodes`` default to the protocol's 30. The ``search`` section is
            kept as the mapping it is (`amot_mj.sweep.load` checks it).

        Raises:
            ConfigError: Naming the field: an unknown or missing key, a bad name, preset,
                method, seed, budget or section, or a protocol 2 check of too few validation
                episodes.
        """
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
        from amot_mj.layouts import check_training_layout

        for p in spec["presets"]:  # a preset, a layout name or a YAML file; never held out
            check_training_layout(load_config(p), f"{where}: training")
        methods = spec["methods"]
        if not isinstance(methods, dict):
            raise ConfigError(f"{where}: methods must be a mapping of {METHODS}, got "
                              f"{methods!r}")
        bad = sorted(map(str, set(methods) - set(METHODS)))
        if bad:
            raise ConfigError(f"{where}: unknown {noun_for(len(bad), 'method')} {bad}; use "
                              f"{METHODS}")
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
        from amot_mj.sweep import protocol as pr

        proto = pr.check_protocol(where, spec["protocol"]) if "protocol" in spec else 1
        ev = EvaluateSpec.check(f"{where}: evaluate", spec["evaluate"]) \
            if "evaluate" in spec else None
        val = ValidationSpec.check(f"{where}: 'validation'", spec["validation"]) \
            if spec.get("validation") is not None else None
        if proto >= 2:  # separate selection seeds, >= 30 validation episodes per check
            n = pr.default_episodes(proto)
            if ev is None or "val_episodes" not in spec["evaluate"]:
                ev = EvaluateSpec(**{**(spec.get("evaluate") or {}), "val_episodes": n})
            if val is None or "episodes" not in spec["validation"]:
                val = ValidationSpec(**{**(spec.get("validation") or {}), "episodes": n})
            pr.check_validation_episodes(f"{where}: validation.episodes", proto, val.episodes)
            for sec, d in [("executors", ex), *ms.items()]:
                if d is not None:
                    pr.check_validation_episodes(
                        f"{where}: {'' if sec == 'executors' else 'methods.'}{sec}.args."
                        "eval_episodes", proto, d.args.get("eval_episodes"))
        if val is not None:
            _check_validation_args(where, ms, val, "validation" in spec)
        if "runs_dir" in spec:  # accepted once and never read: an error, not a silent no-op
            raise ConfigError(f"{where}: runs_dir is not read from a sweep file; where the run "
                              "folders live is the command line's --runs (or --storage): "
                              "remove runs_dir")
        table = None
        if "table" in spec:
            from amot_mj.sweep.table_spec import TableSpec

            table = TableSpec.check(f"{where}: table", spec["table"], proto, spec["presets"],
                                    methods)
        return cls(spec["name"], spec["presets"], spec["seeds"], ms, ex, ev, val,
                   spec.get("search"), spec.get("runs_dir"), proto, table)


def _check_validation_args(where: str, methods: dict, val: ValidationSpec, given: bool) -> None:
    """The sweep sets every learned method's ``eval_every`` and ``eval_episodes`` itself from
    its validation (``val``): a method's args that set them too would override it in some
    trainings and not in others, so they are refused, naming both places."""
    source = "validation" if given else "protocol 2's validation (no validation block given)"
    for m, d in methods.items():
        for arg, key in (("eval_every", "every"), ("eval_episodes", "episodes")):
            if arg in d.args:
                raise ConfigError(
                    f"{where}: methods.{m}.args.{arg} = {d.args[arg]!r} and {source}.{key} = "
                    f"{getattr(val, key)} both set {m}'s {arg}; the sweep sets --"
                    f"{arg.replace('_', '-')} itself from its validation, the same for every "
                    f"learned method: keep validation.{key} and remove {arg} from "
                    f"methods.{m}.args")
