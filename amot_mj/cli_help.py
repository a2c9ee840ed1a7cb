"""The commands' ``--help``: each option's default once and in one form, the fixed values of a
list option shown once, the examples as they are written (`amot_mj.cli.parse` uses `Help`)."""

from __future__ import annotations

import argparse

__all__ = ["DEFAULT_MARK", "Help", "shown_default"]

DEFAULT_MARK = "(default: "  # the one form of a default in --help


class Help(argparse.RawDescriptionHelpFormatter):
    """Each option's default once and in one form, ``(default: X)``: appended to its help unless
    the help already says it so (an option whose default None stands for something, such as
    "the preset's"), and left out where the default is None or empty. A flag's default reads
    ``on`` or ``off``, a list's as it is typed (``greedy oracle``). The fixed values of a list
    option shown once; the examples at the end as they are written."""

    def _get_help_string(self, action):
        text = action.help or ""
        if DEFAULT_MARK in text or action.default in (None, [], (), argparse.SUPPRESS):
            return text
        return f"{text} {DEFAULT_MARK}{shown_default(action.default)})".lstrip()

    def _format_args(self, action, default_metavar):
        """One or more of fixed values: their set once, ``{a,b,c} [...]``, not twice."""
        if action.choices is not None and action.nargs == "+":
            return f"{self._metavar_formatter(action, default_metavar)(1)[0]} [...]"
        return super()._format_args(action, default_metavar)


def shown_default(value) -> str:
    """An option's default as ``--help`` shows it: ``on``/``off`` for a flag, a list's values as
    they are typed, anything else as `str` (a ``%`` doubled for argparse's formatting).

    Args:
        value: The default.

    Returns:
        Its text.
    """
    if isinstance(value, bool):
        text = "on" if value else "off"
    elif isinstance(value, (list, tuple)):
        text = " ".join(map(str, value))
    else:
        text = str(value)
    return text.replace("%", "%%")
