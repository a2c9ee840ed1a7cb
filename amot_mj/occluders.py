"""Static occluders of a config (beyond the paper): boxes and pillars that block camera-to-target
lines of sight. ``occluders`` in a config is a list of ``{kind: box, x, y, hx, hy, height}``
(half extents) or ``{kind: pillar, x, y, radius, height}``; `normalise` checks it and turns it
into tuples, `occluder_dict` turns a tuple back into its mapping."""

from __future__ import annotations

import math

from amot_mj.errors import ConfigError
from amot_mj.values import real as _real

__all__ = ["OCCLUDER_FIELDS", "normalise", "occluder_dict"]


OCCLUDER_FIELDS = {"box": ("x", "y", "hx", "hy", "height"), "pillar": ("x", "y", "radius", "height")}


def occluder_dict(o: tuple) -> dict:
    """The YAML / JSON form of a normalised occluder tuple."""
    kind, x, y, a, b, h = o
    if kind == "box":
        return {"kind": kind, "x": x, "y": y, "hx": a, "hy": b, "height": h}
    return {"kind": kind, "x": x, "y": y, "radius": a, "height": h}


def normalise(value, size: float) -> tuple:
    """Normalise ``occluders`` to ((kind, x, y, half_x, half_y, height), ...); ConfigError."""
    if value is None:
        return ()
    if isinstance(value, (str, bytes)) or not isinstance(value, (list, tuple)):
        raise ConfigError(f"config field occluders={value!r} must be a list of mappings "
                          "{kind: box|pillar, ...}")
    out = []
    for k, o in enumerate(value):
        if isinstance(o, tuple) and len(o) == 6 and o[0] in OCCLUDER_FIELDS:
            o = occluder_dict(o)
        if not isinstance(o, dict) or not isinstance(o.get("kind"), str) \
                or o["kind"] not in OCCLUDER_FIELDS:
            raise ConfigError(f"config field occluders[{k}]={o!r} must be a mapping with kind "
                              f"box or pillar")
        need = OCCLUDER_FIELDS[o["kind"]]
        if set(o) != {"kind", *need}:
            raise ConfigError(f"config field occluders[{k}] ({o['kind']}) needs exactly the keys "
                              f"{['kind', *need]}, got {sorted(o)}")
        try:
            vals = {f: _real(o[f]) for f in need}
        except (TypeError, ValueError):
            raise ConfigError(f"config field occluders[{k}]: {need} must be numbers") from None
        if not all(math.isfinite(v) for v in vals.values()):
            raise ConfigError(f"config field occluders[{k}]: values must be finite")
        a = vals["hx"] if o["kind"] == "box" else vals["radius"]
        b = vals["hy"] if o["kind"] == "box" else vals["radius"]
        if min(a, b, vals["height"]) <= 0:
            raise ConfigError(f"config field occluders[{k}]: sizes and height must be > 0")
        if not (a <= vals["x"] <= size - a and b <= vals["y"] <= size - b):
            raise ConfigError(f"config field occluders[{k}] at ({vals['x']}, {vals['y']}) does not "
                              f"fit inside the arena [0, {size}]^2")
        out.append((o["kind"], vals["x"], vals["y"], a, b, vals["height"]))
    return tuple(out)
