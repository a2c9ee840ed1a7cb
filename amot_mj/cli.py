"""Scripts are thin `main()`s over the library: a dataclass of arguments, one help line per field."""

from __future__ import annotations

import argparse
import dataclasses
import types
import typing
from dataclasses import MISSING, field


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
