"""Words for counts in messages: `plural` gives ``"1 episode"`` and ``"2 episodes"``, `noun_for`
the word alone (``"unknown key ['a']"``, ``"unknown keys ['a', 'b']"``)."""

from __future__ import annotations

__all__ = ["noun_for", "plural"]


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
    return f"{n:{fmt}} {noun_for(n, noun, many)}"


def noun_for(n, word: str, many: str | None = None) -> str:
    """``word`` in the number ``n`` takes, without ``n``: singular for exactly one, else ``many``
    (default: `plural_of` ``word``); for a count the message shows another way (a list).

    Args:
        n: The count.
        word: The singular.
        many: The plural; None: `plural_of` ``word``.

    Returns:
        The word.
    """
    return word if n == 1 else (many if many is not None else plural_of(word))
