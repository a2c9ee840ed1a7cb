"""The trainer settings a sweep file's ``args`` (and search ranges) give: which trainer each
section trains with (`TRAINER`), the settings the sweep sets itself (`RESERVED`,
`RUN_CONTROL`), and their checks (`check_trainer_args`)."""

from __future__ import annotations

from amot_mj.errors import ConfigError

# the trainer (`amot_mj.trainers.TRAINERS`) of each section of a sweep file
TRAINER = {"hrl": "coordinator", "hrl_bc": "coordinator", "mappo": "marl", "mappo_bc": "marl",
           "maddpg": "marl", "executors": "executor"}
# the settings a sweep sets itself: a sweep file's args never give them
RESERVED = {"executor": {"k", "run_name", "runs_dir", "total_steps", "seed"},
            "coordinator": {"preset", "executors", "run_name", "runs_dir", "total_steps", "seed"},
            "marl": {"algo", "preset", "run_name", "runs_dir", "total_steps", "seed"}}
RUN_CONTROL = {"resume", "progress", "stop_after"}  # the sweep's own, for every trainer
COUNTS = {"n_envs", "n_steps", "batch_size", "checkpoint_every", "eval_every", "eval_episodes",
          "hidden", "bc_epochs", "bc_patience", "episode_steps", "num_worlds",
          "train_every", "rollout", "epochs", "minibatches"}  # integers >= 1


def _is_int(v) -> bool:
    return isinstance(v, int) and not isinstance(v, bool)


def trainer_fields(trainer: str) -> dict:
    """{setting: type hint} of a trainer's settings dataclass (`amot_mj.train.settings`)."""
    import dataclasses
    import typing

    from amot_mj.trainers import TRAINERS

    cls = TRAINERS[trainer][0]
    hints = typing.get_type_hints(cls)
    return {f.name: hints[f.name] for f in dataclasses.fields(cls)}


# Float options with a meaning outside which a training would stop: checked in the sweep file
FLOAT_RANGES = {"learning_rate": (0.0, 1.0), "lr": (0.0, 1.0), "critic_lr": (0.0, 1.0),
                "bc_lr": (0.0, 1.0), "gamma": (0.0, 1.0), "gae_lambda": (0.0, 1.0),
                "ent_coef": (0.0, 1.0), "explore_eps": (0.0, 1.0), "clip_range": (0.0, 1.0),
                "tau": (0.0, 1.0), "temperature": (0.0, 100.0)}
POSITIVE = {"learning_rate", "lr", "critic_lr", "bc_lr", "clip_range", "tau",
            "temperature"}  # > 0, not >= 0


def check_trainer_args(where: str, trainer: str, args, allow_reserved: bool = False) -> dict:
    """A sweep file's ``args`` for ``trainer``: a mapping of its known settings (not those the
    sweep sets itself), each of the setting's type and range.

    Args:
        where: Where ``args`` sits in the sweep file (``"sweep file x.yaml: executors.args"``),
            the prefix of every message.
        trainer: ``"executor"``, ``"coordinator"`` or ``"marl"`` (`amot_mj.trainers.TRAINERS`).
        args: The section's ``args`` as read from YAML; None stands for no arguments.
        allow_reserved: Accept the settings the sweep sets itself (`RESERVED`); the run-control
            settings (`RUN_CONTROL`) are refused either way.

    Returns:
        ``args`` itself, unchanged ({} for None).

    Raises:
        ConfigError: Naming the field: not a mapping, an unknown or reserved setting, or a
            value of the wrong type or out of range.
    """
    import math
    import types
    import typing

    from amot_mj.cli import MAX_ENVS, MAX_TOTAL_STEPS

    if args is None:
        return {}
    if not isinstance(args, dict):
        raise ConfigError(f"{where} must be a mapping of {describe(trainer)} settings, got "
                          f"{args!r}")
    fields = trainer_fields(trainer)
    for name, value in args.items():
        at = f"{where}.{name}"
        if not isinstance(name, str) or name not in fields:
            raise ConfigError(f"{at}: {name!r} is not a setting of {describe(trainer)}; known: "
                              f"{sorted(set(fields) - RESERVED[trainer] - RUN_CONTROL)}")
        if name in RUN_CONTROL or (name in RESERVED[trainer] and not allow_reserved):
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
            lo, hi = FLOAT_RANGES.get(name, (-math.inf, math.inf))
            ok = isinstance(value, (int, float)) and not isinstance(value, bool) and \
                math.isfinite(value) and lo <= value <= hi and (value > 0 or name not in POSITIVE)
            if not ok and name in FLOAT_RANGES:
                raise ConfigError(f"{at} = {value!r} must be a number in "
                                  f"{'(' if name in POSITIVE else '['}{lo}, {hi}]")
        elif hint is str:
            ok = isinstance(value, str) and value.strip() != "" and not value.startswith("-")
        elif typing.get_origin(hint) in (list, tuple) and typing.get_args(hint)[:1] == (str,):
            ok = isinstance(value, list) and len(value) >= 1 and all(  # --set key=value pairs
                isinstance(x, str) and "=" in x and not x.startswith("-") for x in value)
        elif typing.get_origin(hint) in (list, tuple):
            top = 4096 if name == "net_arch" else 1_000_000  # widths: as the settings allow
            ok = isinstance(value, list) and len(value) >= 1 and all(
                _is_int(x) and 1 <= x <= top for x in value)
        else:
            ok = False
        if not ok:
            kind = getattr(hint, "__name__", str(hint))
            listed = typing.get_origin(hint) in (list, tuple)
            raise ConfigError(f"{at} = {value!r} is not a valid {kind}"
                              + (" (a value never starts with '-')" if hint is str else
                                 " (a non-empty list of key=value strings)"
                                 if listed and typing.get_args(hint)[:1] == (str,) else
                                 " (a non-empty list of integers >= 1)" if listed else ""))
    return args


def describe(trainer: str) -> str:
    """A trainer as a message names it: ``the marl trainer (amot-mj train-marl)``."""
    return f"the {trainer} trainer (amot-mj train-{trainer})"
