"""The one path rule: a name that becomes part of a path is a plain name, and every path built
from user input is resolved and checked to lie under its root. The lowest layer: no imports
beyond the standard library and `amot_mj.errors`.

* `check_name(name, what)`: ``[A-Za-z0-9._-]+``, not ``.`` or ``..``, at most `MAX_NAME` characters
  (a config's ``name``, a run's ``--run-name``, a sweep's or a method's name).
* `check_out(name, value, suffixes)` and `check_writable(flag, folder)`: an output file
  argument, and a folder that takes a new file, checked before any work.
* `check_length(flag, value)`: a path given by the user fits the file system's limits (a name
  of at most `MAX_COMPONENT` bytes, the whole at most `MAX_PATH`), checked before it is used.
* `shown(text)`: a long name cut for an error message (its start, then its length), and
  `os_error_line(err)`: an OS error about a path that no check caught, as one short line.
* `under(root, *parts, what)`: ``root / parts`` resolved, refused unless it lies under ``root``
  resolved (symbolic links followed), so ``..`` or a link cannot lead a write elsewhere.
"""

from __future__ import annotations

import errno
import re
from pathlib import Path

from amot_mj.errors import ConfigError, UsageError

MAX_NAME = 128
NAME_RE = re.compile(r"[A-Za-z0-9._-]+")
MAX_COMPONENT = 255  # bytes in one file or folder name of a path (NAME_MAX of Linux and macOS)
MAX_PATH = 4096  # bytes in a whole path (PATH_MAX of Linux)
SHOWN = 60  # characters of a long name an error message shows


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


def shown(text, limit: int = SHOWN) -> str:
    """``text`` for an error message: as it is where it is short, else its first ``limit``
    characters, ``...`` and its length, so that an error never echoes a huge argument.

    Args:
        text: A path, a name or any value (bytes are decoded, undecodable bytes escaped).
        limit: The most characters kept.

    Returns:
        The text, or ``<first limit characters>... (<n> characters)``.
    """
    if isinstance(text, bytes):
        text = text.decode("utf-8", "backslashreplace")
    text = str(text)
    return text if len(text) <= limit else f"{text[:limit]}... ({len(text)} characters)"


def check_length(flag: str, value):
    """A path the user gave fits the file system's limits: each name in it at most
    `MAX_COMPONENT` bytes, the whole at most `MAX_PATH` bytes. Checked before the path is used,
    since the operating system refuses a longer one only when it is touched.

    Args:
        flag: The argument named in errors (``--out``).
        value: The path (a str or os.PathLike); a ``file://`` URI's path is checked, another
            URI (``gs://``, ``s3://``) and None are returned unchecked.

    Returns:
        ``value``, unchanged.

    Raises:
        PathError: A name in the path, or the whole path, is too long; the message shows the
            start of it and its length, never all of it.
    """
    import os

    if value is None or isinstance(value, bool) or not isinstance(value, (str, os.PathLike)):
        return value
    text = os.fspath(value)
    if isinstance(text, str) and "://" in text:
        if not text.startswith("file://"):
            return value
        text = text[len("file://"):]
    data = os.fsencode(text)
    if len(data) > MAX_PATH:
        raise PathError(f"{flag} {shown(value)} is {len(data)} bytes long, more than the "
                        f"{MAX_PATH} a path may have; give a shorter path")
    for part in data.split(b"/"):
        if len(part) > MAX_COMPONENT:
            name = "" if part == data else f": the name {shown(part)}"
            raise PathError(f"{flag} {shown(value)}{name} is {len(part)} bytes long, more than "
                            f"the {MAX_COMPONENT} a file or folder name may have; give a shorter "
                            "name")
    return value


def check_path_fields(cls, ns) -> None:
    """`check_length` for each path argument of a command: the fields of the dataclass ``cls``
    marked ``path`` in their metadata (``amot_mj.cli.arg(path=True)``), as parsed into ``ns``.

    Args:
        cls: The command's dataclass of arguments.
        ns: The parsed arguments (an ``argparse.Namespace``); a list value is checked item by
            item, None is not checked.

    Raises:
        PathError: A path argument is too long; the error names it (``--flag``, or the bare name
            of a positional argument).
    """
    import dataclasses

    for f in dataclasses.fields(cls):
        if f.metadata.get("path"):
            positional = (f.default is dataclasses.MISSING and f.default_factory is
                          dataclasses.MISSING) or f.metadata.get("positional", False)
            flag = f.name if positional else f"--{f.name.replace('_', '-')}"
            value = getattr(ns, f.name, None)
            for v in value if isinstance(value, (list, tuple)) else [value]:
                check_length(flag, v)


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
        UsageError: ``value`` is too long (`check_length`), a folder, has another suffix, or its
            folder cannot be written.
    """
    from pathlib import Path

    flag = f"--{name.replace('_', '-')}"
    if value is None:
        return value
    check_length(flag, value)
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
        UsageError: ``folder`` is too long (`check_length`), the nearest existing path is a
            file, or no file can be made there.
    """
    import os
    import tempfile
    from pathlib import Path

    check_length(flag, folder)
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


# What else a path the user gave can make the operating system refuse, where no check caught
# it before (`amot_mj.cli.USER_OS_ERRORS` holds no permission and a file where a folder is
# needed): a name too long, a read-only file system, a loop of symbolic links.
USER_PATH_ERRNOS = frozenset({errno.ENAMETOOLONG, errno.EROFS, errno.ELOOP})


def os_error_line(err: OSError) -> str:
    """An OS error about a path as one short line: what the system said, the path (cut where
    long, `shown`) and the fix.

    Args:
        err: The error, its ``filename`` (and ``filename2``) the path or paths it names.

    Returns:
        ``<what the system said>: <path>; give another path (...)`` without a final newline.
    """
    what = err.strerror or type(err).__name__
    names = [shown(f) for f in (err.filename, err.filename2) if f is not None]
    where = f": {' -> '.join(names)}" if names else ""
    if err.errno == errno.ENAMETOOLONG:
        fix = (f"give a shorter path (each name at most {MAX_COMPONENT} bytes, the whole at "
               f"most {MAX_PATH})")
    elif err.errno in (errno.EACCES, errno.EPERM, errno.EROFS):
        fix = "give a path you may write to (or read, for an input)"
    elif err.errno == errno.ELOOP:
        fix = "give a path without a loop of symbolic links"
    else:
        fix = "give another path"
    return " ".join(f"{what}{where}; {fix}".split())
