"""Words for counts in messages: `plural` gives ``"1 episode"`` and ``"2 episodes"``."""

from __future__ import annotations

__all__ = ["plural"]


def plural_of(noun: str) -> str:
    """The English plural of a regular ``noun`` (its last word): ``episode`` -> ``episodes``,
    ``entry`` -> ``entries``, ``mismatch`` -> ``mismatches``."""
    if noun.endswith("y") and noun[-2:-1] not in ("a", "e", "i", "o", "u"):
        return noun[:-1] + "ies"
    if noun.endswith(("s", "x", "z", "ch", "sh")):
        return noun + "es"
    return noun + "s"


def plural(n, noun: str, many: str | None = None, fmt: str = "") -> str:
    """``n`` (formatted with ``fmt``, e.g. ``","``) and ``noun`` in the number ``n`` takes:
    singular for exactly one, else ``many`` (default: `plural_of` ``noun``)."""
    word = noun if n == 1 else (many if many is not None else plural_of(noun))
    return f"{n:{fmt}} {word}"
