"""The one path rule: a name that becomes a path (a sweep, a run, a method's run folder) is a
plain name, and every path built from one stays under its root."""

from __future__ import annotations

import re
from pathlib import Path

from amot_mj.errors import ConfigError

PLAIN_NAME = re.compile(r"[A-Za-z0-9._-]+")


def is_plain_name(name) -> bool:
    """``[A-Za-z0-9._-]+`` and not ``.`` or ``..``."""
    return isinstance(name, str) and PLAIN_NAME.fullmatch(name) is not None \
        and name not in (".", "..")


def check_plain_name(name, what: str, error=ConfigError) -> str:
    """``name`` if it is a plain name, else ``error`` naming ``what`` and the rule."""
    if not is_plain_name(name):
        raise error(f"{what} {name!r} is not a plain name: use letters, digits, '.', '_' and '-' "
                    "only (no '/', not '.' or '..'), since it becomes a folder name")
    return name


def under(root: str | Path, *parts: str, what: str = "path", error=ConfigError) -> Path:
    """``root / parts`` resolved, checked to lie under ``root`` (resolved)."""
    base = Path(root).resolve()
    path = base.joinpath(*parts).resolve()
    if path != base and base not in path.parents:
        raise error(f"{what} {path} leaves {base}; use plain names")
    return path
