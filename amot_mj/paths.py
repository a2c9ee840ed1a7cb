"""The one path rule: a name that becomes part of a path is a plain name, and every path built
from user input is resolved and checked to lie under its root. The lowest layer: no imports
beyond the standard library and `amot_mj.errors`.

* `check_name(name, what)`: ``[A-Za-z0-9._-]+``, not ``.`` or ``..``, at most `MAX_NAME` characters
  (a config's ``name``, a run's ``--run-name``, a sweep's or a method's name).
* `check_out(name, value, suffixes)` and `check_writable(flag, folder)`: an output file
  argument, and a folder that takes a new file, checked before any work.
* `under(root, *parts, what)`: ``root / parts`` resolved, refused unless it lies under ``root``
  resolved (symbolic links followed), so ``..`` or a link cannot lead a write elsewhere.
"""

from __future__ import annotations

import re
from pathlib import Path

from amot_mj.errors import ConfigError, UsageError

MAX_NAME = 128
NAME_RE = re.compile(r"[A-Za-z0-9._-]+")


class PathError(UsageError):
    """A name that would become a path is not a plain name, or a path leaves its root."""


def is_plain_name(name) -> bool:
    """``[A-Za-z0-9._-]+``, at most `MAX_NAME` characters, and not ``.`` or ``..``."""
    return (isinstance(name, str) and len(name) <= MAX_NAME and NAME_RE.fullmatch(name) is not None
            and name not in (".", ".."))


def check_name(name, what: str = "name") -> str:
    """``name`` if it is a plain name (letters, digits, ``.``, ``_``, ``-``; not ``.`` or
    ``..``); `PathError` naming ``what`` otherwise."""
    if not is_plain_name(name):
        raise PathError(f"{what} {name!r:.160} is not a plain name: use 1 to {MAX_NAME} letters, "
                        "digits, '.', '_' or '-' (no '/', no '..'), since it names a folder")
    return name


def check_plain_name(name, what: str, error=ConfigError) -> str:
    """`check_name` for a name read from a file: raises ``error`` (default `ConfigError`)."""
    try:
        return check_name(name, what)
    except PathError as err:
        raise error(str(err)) from None


def under(root: str | Path, *parts: str | Path, what: str = "path", error=None) -> Path:
    """``root / parts``, resolved, if it lies under ``root`` (resolved); `PathError` (or
    ``error``) otherwise."""
    base = Path(root).resolve()
    path = base.joinpath(*parts).resolve()
    if path != base and base not in path.parents:
        raise (error or PathError)(f"{what} {Path(root).joinpath(*parts)} resolves to {path}, "
                                   f"outside {base}; give a plain name that stays under it")
    return path


def check_out(name: str, value, suffixes: tuple[str, ...] = ()) -> str:
    """An output file argument: not a folder, and (where given) one of ``suffixes``.

    Args:
        name: The argument's field name (named ``--<name>``, ``_`` as ``-``, in errors).
        value: The output path; None is returned unchecked.
        suffixes: The suffixes allowed, lower case with their dot (``(".mp4",)``); (): any.

    Returns:
        ``value``, unchanged.

    Raises:
        UsageError: ``value`` is a folder, has another suffix, or its folder cannot be written.
    """
    from pathlib import Path

    flag = f"--{name.replace('_', '-')}"
    if value is None:
        return value
    p = Path(value)
    if p.is_dir():
        raise UsageError(f"{flag} {value} is a directory; give a file name"
                         + (f" ending in {' or '.join(suffixes)}" if suffixes else ""))
    if suffixes and p.suffix.lower() not in suffixes:
        raise UsageError(f"{flag} {value} must end in {' or '.join(suffixes)}")
    check_writable(flag, p.parent)
    return value


def check_writable(flag: str, folder) -> None:
    """UsageError unless ``folder`` (or, where it does not exist yet, its nearest existing
    parent) takes a new file: tried with a temporary file, before any work is done, so that an
    unwritable output fails at once rather than after the work.

    Args:
        flag: The argument named in errors (``--out``).
        folder: The folder the output goes to; it need not exist yet.

    Raises:
        UsageError: The nearest existing path is a file, or no file can be made there.
    """
    import os
    import tempfile
    from pathlib import Path

    where = Path(folder).expanduser().absolute()
    while not where.exists() and where != where.parent:
        where = where.parent
    if not where.is_dir():
        raise UsageError(f"{flag}: {where} is a file, not a folder; give another output place")
    try:
        fd, name = tempfile.mkstemp(dir=where, prefix=".amot-mj-write-test-")
        os.close(fd)
        os.unlink(name)
    except OSError as err:
        raise UsageError(f"{flag}: cannot write in {where} ({err.strerror or err}); give a "
                         "folder you can write to") from None
