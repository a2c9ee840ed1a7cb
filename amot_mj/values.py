"""Checks of plain values that every part of a config shares."""

from __future__ import annotations

import numbers

__all__ = ["real"]


def real(v) -> float:
    """A real number (not a bool or a string) as a float; ValueError otherwise."""
    if isinstance(v, bool) or not isinstance(v, numbers.Real):
        raise ValueError(f"{v!r:.40} is not a number")
    try:
        return float(v)
    except OverflowError:
        raise ValueError(f"{str(v)[:40]}... is too large") from None
