"""The errors amot_mj raises for bad input: each names what is wrong and how to fix it.

Every one derives from `AmotError`, which the scripts turn into one line on stderr and exit
status 2 (see `amot_mj.cli.run_main`); anything else that escapes a script is a bug. Each
also derives from the built-in type a caller would expect (``ValueError`` for bad values and
files, ``RuntimeError`` for a failing simulation or GL), so ``except ValueError`` keeps working.
"""

from __future__ import annotations


class AmotError(Exception):
    """Base of every user-facing amot_mj error."""


class ConfigError(AmotError, ValueError):
    """A config field (or a combination of fields) is not allowed."""


class UsageError(AmotError, ValueError):
    """A function or script argument is not allowed (``--episodes 0``, a seed out of range)."""


class ArgumentTypeError(UsageError, TypeError):
    """A function argument of the wrong type (``env.step(None)``, ``ExecutorEnv(k="x")``); also
    a ``TypeError``, as Python's own would be. `wrong_type` builds it."""


def wrong_type(where: str, arg: str, value, expected: str) -> ArgumentTypeError:
    """The error for an argument of the wrong type: it names the argument, the type given and
    the type expected, the one wording of every entry point's type check.

    Args:
        where: The call, as the user wrote it (``"ExecutorEnv(k=...)"``, ``"make_policy"``).
        arg: The argument's name.
        value: What was given (its type and the start of its repr are named).
        expected: What the argument takes, as words (``"an int in 0..8"``).

    Returns:
        The `ArgumentTypeError` to raise.
    """
    return ArgumentTypeError(f"{where}: {arg} must be {expected}, got {type(value).__name__} "
                             f"{_short_repr(value)}")


def _short_repr(value) -> str:
    """The first 60 characters of ``repr(value)`` (a placeholder where repr itself fails)."""
    try:
        text = repr(value)
    except Exception:  # a hostile __repr__ must not hide the type error
        return "(unprintable)"
    return text if len(text) <= 60 else text[:57] + "..."


class FileFormatError(AmotError, ValueError):
    """A file amot_mj reads (JSON metadata, weights, a checkpoint) is missing pieces or corrupt."""


class MissingFileError(AmotError, FileNotFoundError):
    """A file or folder amot_mj was asked to read (a policy, a run, its executors) is not there;
    the message names it and what to give instead."""


class PhysicsError(AmotError, RuntimeError):
    """MuJoCo reported an unstable simulation; the message names the settings to change."""


class GLUnavailableError(AmotError, RuntimeError):
    """No OpenGL backend for offscreen rendering."""


class ProtocolError(ConfigError):
    """A frozen sweep protocol does not match this checkout (its sweep file, the code's tree,
    the commit), or the checkout cannot be identified (not a git checkout, uncommitted code)."""
