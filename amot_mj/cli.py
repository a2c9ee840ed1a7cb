"""Scripts are thin `main()`s over the library: a dataclass of arguments, one help line per field."""

from __future__ import annotations

import argparse
import dataclasses
import sys
import types
import typing
from dataclasses import MISSING, field

from amot_mj.errors import AmotError, UsageError

MAX_TOTAL_STEPS = 10 ** 9  # per training run (environment steps or coordinator decisions)
MAX_ENVS = 1024  # environment copies per training run


def arg(default=MISSING, help: str = "", positional: bool = False, **kw):
    """A dataclass field with a help line (``default_factory`` allowed through ``kw``).

    A field without a default, or with ``positional=True``, is a positional argument."""
    meta = {"help": help, "positional": positional}
    if default is MISSING:
        return field(metadata=meta, **kw)
    return field(default=default, metadata=meta, **kw)


def parse(cls, argv=None, description: str | None = None):
    """Parse argv into the dataclass ``cls``; bool fields become --flag / --no-flag."""
    p = argparse.ArgumentParser(description=description or cls.__doc__,
                                formatter_class=argparse.ArgumentDefaultsHelpFormatter)
    hints = typing.get_type_hints(cls)
    for f in dataclasses.fields(cls):
        t = hints[f.name]
        origin, args = typing.get_origin(t), typing.get_args(t)
        optional = origin in (typing.Union, types.UnionType) and type(None) in args
        if optional:
            t = next(a for a in args if a is not type(None))
            origin, args = typing.get_origin(t), typing.get_args(t)
        name = "--" + f.name.replace("_", "-")
        kw = {"help": f.metadata.get("help", "")}
        default = f.default if f.default is not MISSING else (
            f.default_factory() if f.default_factory is not MISSING else None)
        positional = (f.default is MISSING and f.default_factory is MISSING) or \
            f.metadata.get("positional", False)
        if t is bool:
            p.add_argument(name, action=argparse.BooleanOptionalAction, default=default, **kw)
            continue
        if origin in (list, tuple):
            kw.update(nargs="+", type=args[0])
        else:
            kw["type"] = t
        if positional:
            if f.default is not MISSING:
                kw.update(nargs="?", default=default)
            p.add_argument(f.name, **kw)
        else:
            p.add_argument(name, dest=f.name, default=default, **kw)
    ns = p.parse_args(argv)
    return cls(**vars(ns))


def check_range(name: str, value, lo, hi):
    """A script argument must lie in [lo, hi]; UsageError names it otherwise."""
    if isinstance(value, bool) or not isinstance(value, (int, float)) or not lo <= value <= hi:
        raise UsageError(f"--{name.replace('_', '-')} {value!r} is out of range; allowed "
                         f"{lo}..{hi}")
    return value


def check_training_args(a) -> None:
    """The budget and seed arguments every training script shares (`amot_mj.seeds` sizes the
    seed blocks for these bounds)."""
    from amot_mj import seeds

    check_range("total_steps", a.total_steps, 1, MAX_TOTAL_STEPS)
    check_range("n_envs", a.n_envs, 1, MAX_ENVS)
    check_range("seed", a.seed, 0, seeds.MAX_TRAIN_SEED)
    for name in ("checkpoint_every", "eval_every", "eval_episodes"):
        if hasattr(a, name):
            check_range(name, getattr(a, name), 1, MAX_TOTAL_STEPS)
    if getattr(a, "stop_after", None) is not None:
        check_range("stop_after", a.stop_after, 1, MAX_TOTAL_STEPS)


def run_options(a) -> dict:
    """The run-control arguments the SB3 phases share, as keyword arguments."""
    out = {k: getattr(a, k) for k in ("eval_episodes", "resume", "progress", "checkpoint_every",
                                      "eval_every", "stop_after")}
    if getattr(a, "workers", 0):
        out["workers"] = a.workers
    return out


def one_line(err: BaseException) -> str:
    msg = err.args[0] if isinstance(err, KeyError) and err.args else str(err)
    return " ".join(str(msg).split()) or type(err).__name__


def run_main(main, argv=None) -> int:
    """Run a script's ``main``: a user error (an `amot_mj.errors.AmotError`, a missing or existing
    file) prints one line ``error: ...`` on stderr and returns 2; anything else is a bug and
    keeps its traceback."""
    try:
        rc = main(argv)
    except (AmotError, FileNotFoundError, FileExistsError) as err:
        print(f"error: {one_line(err)}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print("interrupted; a training run continues with --resume", file=sys.stderr)
        return 130
    return rc if isinstance(rc, int) else 0
