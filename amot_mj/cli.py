"""Scripts are thin `main()`s over the library: a dataclass of arguments, one help line per field."""

from __future__ import annotations

import argparse
import dataclasses
import sys
import types
import typing
from dataclasses import MISSING, field

from amot_mj.cli_help import Help as _Help
from amot_mj.devices import check_device
from amot_mj.errors import AmotError, UsageError
from amot_mj.paths import check_out, check_path_fields, check_writable  # noqa: F401

MAX_TOTAL_STEPS = 10 ** 9  # per training run (environment steps or coordinator decisions)
MAX_ENVS = 1024  # environment copies per training run


def arg(default=MISSING, help: str = "", positional: bool = False, extend: bool = False,
        choices: tuple | None = None, hidden: bool = False, path: bool = False, **kw):
    """A dataclass field with a help line (``default_factory`` allowed through ``kw``).

    Args:
        default: The argument's default; left out (and no ``default_factory``): a positional
            argument the command line must give.
        help: The argument's line in ``--help``.
        positional: Make the field a positional argument even with a default (then optional).
        extend: For a list field: the option may be given more than once, and the values add up.
        choices: The fixed values it takes (each element's, for a list); None: any.
        hidden: Leave the argument out of ``--help`` (a testing hook).
        path: The value is a file or folder (or a ``file://`` URI): `parse` refuses one too long
            for the file system (`amot_mj.paths.check_length`) before the command runs.
        **kw: Further keywords of `dataclasses.field`, such as ``default_factory``.

    Returns:
        The `dataclasses.Field`, its options in its metadata for `parse`.
    """
    meta = {"help": help, "positional": positional, "extend": extend, "choices": choices,
            "hidden": hidden, "path": path}
    if default is MISSING:
        return field(metadata=meta, **kw)
    return field(default=default, metadata=meta, **kw)


class _Parser(argparse.ArgumentParser):
    """argparse with its errors on one line, like every other error of the project's scripts:
    ``error: <what>; <prog> --help lists the arguments`` and exit status 2."""

    def error(self, message: str):
        self.exit(2, f"error: {one_line(ValueError(message))}; `{self.prog} --help` lists the "
                     "arguments\n")


def parse(cls, argv=None, description: str | None = None):
    """Parse argv into the dataclass ``cls``; bool fields become --flag / --no-flag. The
    class's ``EXAMPLES`` (command lines), where it has them, end its ``--help``.

    Args:
        cls: A dataclass of arguments, its fields made by `arg`; a field's type sets its
            option's (bool: a flag; list or tuple: one value or more; float: a finite number;
            ``X | None``: as X).
        argv: The arguments; None: ``sys.argv[1:]``.
        description: The text of ``--help`` above the arguments; None: the class's docstring.

    Returns:
        An instance of ``cls`` holding the parsed values.

    Raises:
        SystemExit: After ``--help`` (status 0), or for a bad argument (status 2, one line on
            stderr).
        PathError: A path argument (``arg(path=True)``) is too long for the file system
            (`amot_mj.paths.check_path_fields`).
    """
    ns = build_parser(cls, description).parse_args(argv)
    check_path_fields(cls, ns)
    return cls(**vars(ns))


def build_parser(cls, description: str | None = None) -> argparse.ArgumentParser:
    """The parser `parse` reads ``cls``'s arguments with (its ``--help`` included), unused.

    Args:
        cls: A dataclass of arguments, its fields made by `arg`.
        description: The text of ``--help`` above the arguments; None: the class's docstring.

    Returns:
        The `argparse.ArgumentParser`, one action per field.
    """
    examples = getattr(cls, "EXAMPLES", ())
    epilog = "examples:\n" + "\n".join(f"  {e}" for e in examples) if examples else None
    p = _Parser(description=description or cls.__doc__, epilog=epilog, formatter_class=_Help)
    hints = typing.get_type_hints(cls)
    for f in dataclasses.fields(cls):
        t = hints[f.name]
        origin, args = typing.get_origin(t), typing.get_args(t)
        optional = origin in (typing.Union, types.UnionType) and type(None) in args
        if optional:
            t = next(a for a in args if a is not type(None))
            origin, args = typing.get_origin(t), typing.get_args(t)
        name = "--" + f.name.replace("_", "-")
        text = f.metadata.get("help", "")
        kw = {"help": argparse.SUPPRESS if f.metadata.get("hidden") else text}
        if f.metadata.get("choices"):
            kw["choices"] = f.metadata["choices"]
        default = f.default if f.default is not MISSING else (
            f.default_factory() if f.default_factory is not MISSING else None)
        positional = (f.default is MISSING and f.default_factory is MISSING) or \
            f.metadata.get("positional", False)
        if t is bool:
            action = p.add_argument(name, action=argparse.BooleanOptionalAction, default=default,
                                    **kw)
            action.help = kw["help"]  # no argparse "(default: ...)" of its own: `Help` adds it
            continue
        if origin in (list, tuple):
            kw.update(nargs="+", type=args[0])
            if f.metadata.get("extend"):  # given more than once, the values add up
                kw["action"] = "extend"
        else:
            kw["type"] = _finite if t is float else t
        if origin in (list, tuple) and args[0] is float:
            kw["type"] = _finite
        if positional:
            if f.default is not MISSING:
                kw.update(nargs="?", default=default)
            p.add_argument(f.name, **kw)
        else:
            p.add_argument(name, dest=f.name, default=default, **kw)
    return p


def _finite(text: str) -> float:
    """A float option's value: a finite number (argparse names the option when this raises)."""
    import math

    value = float(text)
    if not math.isfinite(value):
        raise ValueError(f"{text} is not a finite number")
    return value


_finite.__name__ = "finite number"  # argparse's message: "invalid finite number value: 'nan'"


def set_arg():
    """The ``--set key=value ...`` field every command that builds a config has.

    Returns:
        A field (`arg`) of a list of ``key=value`` strings, empty by default, that may be given
            more than once.
    """
    return arg(default_factory=list, extend=True,
               help="config overrides key=value, each value in YAML (e.g. --set "
                    "detector_noise_px=2.0 episode_steps=100 'mounts=[[0, 50], [50, 0]]'); "
                    "any field of the config (docs/design.md), checked as a config file is")


def config_overrides(a, flags: dict[str, str] | None = None) -> dict:
    """The config overrides of a command's arguments ``a``: each shorthand flag of ``flags``
    that is not None, then every ``--set key=value`` (a YAML value).

    A ``--set`` wins over a shorthand left at its default. The values are checked by `Config`
    when the config is built (`amot_mj.config.load_config`).

    Args:
        a: The parsed arguments (a dataclass of `parse`), with a ``set`` field or without one.
        flags: {argument: config field} of the command's shorthand flags; None: none.

    Returns:
        {config field: value}.

    Raises:
        UsageError: A pair without '=', a field set twice, or one set both by ``--set`` and by a
            shorthand given another value than its default.
    """
    defaults = {f.name: f.default for f in dataclasses.fields(a)}
    out = {field: getattr(a, name) for name, field in (flags or {}).items()
           if getattr(a, name) is not None}
    given = {field: f"--{name.replace('_', '-')}" for name, field in (flags or {}).items()
             if getattr(a, name) is not None and getattr(a, name) != defaults.get(name)}
    return {**out, **parse_set_pairs(getattr(a, "set", None) or (), given)}


def parse_set_pairs(items, given: dict | None = None) -> dict:
    """``key=value`` strings (``--set``, or a sweep file's ``set:``) as {key: YAML value}.

    Args:
        items: The ``key=value`` strings; a value is read as YAML, an empty one as None.
        given: {key: the flag that set it} of keys already set elsewhere; None: none.

    Returns:
        {key: the parsed value}, in the order of ``items``.

    Raises:
        UsageError: A pair without '=' or without a key, a key set twice (or already in
            ``given``), or a value that is not YAML.
    """
    import yaml

    from amot_mj.yaml_text import parse_yaml

    out, given = {}, dict(given or {})
    for item in items:
        key, eq, text = str(item).partition("=")
        key = key.strip()
        if not eq or not key:
            raise UsageError(f"--set {item!r:.80} is not key=value (for example --set "
                             "episode_steps=100)")
        if key in given:
            raise UsageError(f"--set {key}= repeats {given[key]}; give the value once")
        try:
            value = parse_yaml(text) if text.strip() else None
        except (yaml.YAMLError, RecursionError) as err:
            raise UsageError(f"--set {key}={text!r:.80}: not a YAML value ("
                             f"{one_line(err)[:200]})") from None
        out[key], given[key] = value, f"--set {key}="
    return out


def check_range(name: str, value, lo, hi):
    """A script argument must lie in [lo, hi]; UsageError names it otherwise.

    Args:
        name: The argument's field name (``n_envs``, named ``--n-envs`` in the error).
        value: The value: an int or a float (a bool is refused).
        lo: The smallest value allowed.
        hi: The largest value allowed.

    Returns:
        ``value``, unchanged.

    Raises:
        UsageError: ``value`` is not a number in [lo, hi].
    """
    if isinstance(value, bool) or not isinstance(value, (int, float)) or not lo <= value <= hi:
        raise UsageError(f"--{name.replace('_', '-')} {value!r} is out of range; allowed "
                         f"{lo}..{hi}")
    return value


def check_paths(a) -> None:
    """``--run-name`` (and ``--k`` sub-runs) become folder names: each a plain name.

    Args:
        a: The parsed arguments; a ``run_name`` that is given (not None) is checked.

    Raises:
        PathError: ``run_name`` is not a plain name (`amot_mj.paths.check_name`).
    """
    from amot_mj.paths import check_name

    if getattr(a, "run_name", None) is not None:
        check_name(a.run_name, "--run-name")


def check_training_args(a) -> None:
    """The budget and seed arguments every training script shares (`amot_mj.seeds` sizes the
    seed blocks for these bounds), the run name (a plain name) and the device.

    Args:
        a: The parsed arguments of a training script: ``total_steps``, ``n_envs`` and ``seed``,
            and where it has them ``device``, ``run_name``, ``checkpoint_every``, ``eval_every``,
            ``eval_episodes`` and ``stop_after``.

    Raises:
        UsageError: The first argument out of range, an unknown device or a run name that is not
            a plain name.
    """
    from amot_mj import seeds

    check_paths(a)
    if hasattr(a, "device"):
        check_device("device", a.device)
    check_range("total_steps", a.total_steps, 1, MAX_TOTAL_STEPS)
    check_range("n_envs", a.n_envs, 1, MAX_ENVS)
    check_range("seed", a.seed, 0, seeds.MAX_TRAIN_SEED)
    for name in ("checkpoint_every", "eval_every", "eval_episodes"):
        if hasattr(a, name):
            check_range(name, getattr(a, name), 1, MAX_TOTAL_STEPS)
    if getattr(a, "stop_after", None) is not None:
        check_range("stop_after", a.stop_after, 1, MAX_TOTAL_STEPS)


def run_options(a) -> dict:
    """The run-control arguments the SB3 phases share, as keyword arguments.

    Args:
        a: The parsed arguments, with ``eval_episodes``, ``resume``, ``progress``,
            ``checkpoint_every``, ``eval_every`` and ``stop_after`` (and perhaps ``workers``).

    Returns:
        {name: value} of those six, and ``workers`` where it is given and not 0.
    """
    out = {k: getattr(a, k) for k in ("eval_episodes", "resume", "progress", "checkpoint_every",
                                      "eval_every", "stop_after")}
    if getattr(a, "workers", 0):
        out["workers"] = a.workers
    return out


def one_line(err: BaseException, limit: int = 1200) -> str:
    """An exception's message on one line (whitespace collapsed; a KeyError's key unquoted; the
    exception's type name when the message is empty), at most about ``limit`` characters: a
    longer one (a huge value quoted back) keeps its start and its end, where the fix is.

    Args:
        err: The exception.
        limit: About the most characters kept (at least 30): two thirds from the start, one
            third from the end, and a note of how many were left out between.

    Returns:
        The message as one line.
    """
    msg = err.args[0] if isinstance(err, KeyError) and err.args else str(err)
    line = " ".join(str(msg).split()) or type(err).__name__
    if len(line) <= max(limit, 30):
        return line
    limit = max(limit, 30)
    head, tail = line[:limit * 2 // 3], line[-(limit // 3):]
    return f"{head} ... [{len(line) - len(head) - len(tail)} characters left out] ... {tail}"


# What a user's input can raise besides the project's own errors: a path that is missing,
# exists, is (or is not) a folder, or may not be written.
USER_OS_ERRORS = (FileNotFoundError, FileExistsError, IsADirectoryError, NotADirectoryError,
                  PermissionError)


def run_main(main, argv=None) -> int:
    """Run a script's ``main``: a user error (an `amot_mj.errors.AmotError`, a missing or existing
    file, a folder where a file is needed, a path that may not be written, is too long, lies on
    a read-only file system or loops) prints one line ``error: ...`` on stderr, a long path cut
    short, and returns 2; anything else is a bug and keeps its traceback.

    Args:
        main: The script's ``main``, called as ``main(argv)``.
        argv: Its arguments; None: the command line.

    Returns:
        The exit status: ``main``'s result where it is an int, else 0; 2 after a user error, a
            closed output pipe or a full disk; argparse's status (0 after ``--help``, 2 for a bad
            argument); 1 for ``sys.exit("message")``; 130 after Ctrl-C.
    """
    from amot_mj import threads

    if not threads.configured():  # a script run directly: the commands' thread count
        threads.for_commands()
    try:
        rc = main(argv)
    except (AmotError, *USER_OS_ERRORS) as err:
        from amot_mj._gl import cwd_gone
        from amot_mj.paths import os_error_line

        bare = isinstance(err, FileNotFoundError) and err.filename is None  # no path: the cwd?
        path_error = not isinstance(err, AmotError) and err.filename is not None
        line = (bare and cwd_gone()) or (path_error and os_error_line(err)) or one_line(err)
        print(f"error: {line}", file=sys.stderr)
        return 2
    except BrokenPipeError:  # stdout's reader went away (`| head`): one line, no traceback
        _silence_stdout()
        print("error: the output's reader closed the pipe before the command finished",
              file=sys.stderr)
        return 2
    except OSError as err:
        import errno

        from amot_mj.paths import USER_PATH_ERRNOS, os_error_line

        if err.errno in USER_PATH_ERRNOS:
            print(f"error: {os_error_line(err)}", file=sys.stderr)
            return 2
        if err.errno not in (errno.ENOSPC, errno.EDQUOT):
            raise
        _silence_stdout()
        print(f"error: no space left to write the output ({one_line(err)}); free some space or "
              "write elsewhere", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print("interrupted; a training run continues with --resume", file=sys.stderr)
        return 130
    except SystemExit as exit_:  # argparse: --help (0) or its one-line error (2)
        if exit_.code is None or isinstance(exit_.code, int):
            return exit_.code or 0
        print(f"error: {one_line(ValueError(exit_.code))}", file=sys.stderr)  # sys.exit("...")
        return 1
    return rc if isinstance(rc, int) else 0


def _silence_stdout() -> None:
    """Point stdout at /dev/null, so that the interpreter's last flush does not fail again."""
    import os

    try:
        devnull = os.open(os.devnull, os.O_WRONLY)
        os.dup2(devnull, sys.stdout.fileno())
        os.close(devnull)
    except (OSError, ValueError, AttributeError):
        pass
