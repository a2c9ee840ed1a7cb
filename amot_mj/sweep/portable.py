"""Results that hold no machine's paths: absolute paths into a sweep's run folders written as
``<runs>/<sweep>/...``."""

from __future__ import annotations

__all__ = ["portable_paths"]


def portable_paths(value, sweep: str):
    """``value`` (a JSON value: dicts, lists and strings, to any depth) with every absolute path
    into the sweep's run folders written as ``<runs>/<sweep>/...``, wherever it stands: a whole
    string, or a path inside a sentence (an evaluation's description of its policy).

    A path into the run folders is one holding ``/<sweep>/seed<s>/`` or ``/<sweep>/search/``, on
    this machine's runs folder or a node's scratch folder; other paths stay.

    Args:
        value: The JSON value.
        sweep: The sweep's name.

    Returns:
        A copy with the paths rewritten (``value`` itself where nothing changes).
    """
    import re

    mark = re.compile(rf"/{re.escape(sweep)}/(?:seed\d+|search)(?:/|$)")
    token = re.compile(r"(?<![\w.~<>-])/[^\s'\"(),;]+")

    def one(path: str) -> str:
        found = list(mark.finditer(path))  # the last: a runs root may hold the sweep's name
        return "<runs>/" + path[found[-1].start() + 1:] if found else path

    def fix(v):
        if isinstance(v, dict):
            return {k: fix(x) for k, x in v.items()}
        if isinstance(v, list):
            return [fix(x) for x in v]
        if isinstance(v, str) and "/" in v:
            return token.sub(lambda t: one(t.group(0)), v)
        return v

    return fix(value)
