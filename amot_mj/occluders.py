"""Static occluders of a config (beyond the paper): boxes and pillars that block camera-to-target
lines of sight. ``occluders`` in a config is a list of ``{kind: box, x, y, hx, hy, height}``
(half extents) or ``{kind: pillar, x, y, radius, height}``; `normalise` checks it and turns it
into tuples, `occluder_dict` turns a tuple back into its mapping."""

from __future__ import annotations

import math

from amot_mj.errors import ConfigError
from amot_mj.values import real as _real

__all__ = ["MAX_OCCLUDERS", "OCCLUDER_FIELDS", "check_mounts", "normalise", "occluder_dict"]

MAX_OCCLUDERS = 64  # a config's occluders (the presets have 5 and 8)
MAX_HEIGHT = 10.0  # an occluder's height, at most this many arena sizes


OCCLUDER_FIELDS = {"box": ("x", "y", "hx", "hy", "height"), "pillar": ("x", "y", "radius", "height")}


def occluder_dict(o: tuple) -> dict:
    """The YAML / JSON form of a normalised occluder tuple.

    Args:
        o: A tuple (kind, x, y, half_x, half_y, height) as `normalise` makes it.

    Returns:
        ``{kind: box, x, y, hx, hy, height}``, or ``{kind: pillar, x, y, radius, height}`` with
            half_x as the radius.
    """
    kind, x, y, a, b, h = o
    if kind == "box":
        return {"kind": kind, "x": x, "y": y, "hx": a, "hy": b, "height": h}
    return {"kind": kind, "x": x, "y": y, "radius": a, "height": h}


def normalise(value, size: float) -> tuple:
    """Normalise ``occluders`` to ((kind, x, y, half_x, half_y, height), ...); ConfigError.

    Args:
        value: The config's ``occluders``: None, or a list or tuple of at most `MAX_OCCLUDERS`
            mappings (or tuples already normalised), each with exactly the keys of its kind in
            `OCCLUDER_FIELDS`; lengths in metres.
        size: The arena's side in metres: each footprint must lie inside [0, size]^2 and each
            height be at most ``MAX_HEIGHT * size``.

    Returns:
        A tuple of (kind, x, y, half_x, half_y, height) tuples, kind a str and the rest floats
            (a pillar's radius as both halves); () for None.

    Raises:
        ConfigError: A bad entry, named by its index.
    """
    if value is None:
        return ()
    if isinstance(value, (str, bytes)) or not isinstance(value, (list, tuple)):
        raise ConfigError(f"config field occluders={value!r} must be a list of mappings "
                          "{kind: box|pillar, ...}")
    if len(value) > MAX_OCCLUDERS:
        raise ConfigError(f"config field occluders has {len(value)} entries, more than the "
                          f"{MAX_OCCLUDERS} allowed; merge neighbouring ones")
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
        if vals["height"] > MAX_HEIGHT * size:
            raise ConfigError(f"config field occluders[{k}]: height {vals['height']:g} is over "
                              f"{MAX_HEIGHT:g} x arena_size = {MAX_HEIGHT * size:g} m")
        if not (a <= vals["x"] <= size - a and b <= vals["y"] <= size - b):
            raise ConfigError(f"config field occluders[{k}] at ({vals['x']}, {vals['y']}) does not "
                              f"fit inside the arena [0, {size}]^2")
        out.append((o["kind"], vals["x"], vals["y"], a, b, vals["height"]))
    return tuple(out)


def check_mounts(occluders: tuple, mounts) -> None:
    """ConfigError where an occluder's footprint covers a camera's mount (the camera would sit
    inside it).

    Args:
        occluders: Normalised occluders (`normalise`).
        mounts: (x, y) of every camera's mount, in metres.

    Raises:
        ConfigError: An occluder's footprint holds a mount (its edge included).
    """
    for k, (kind, x, y, a, b, _) in enumerate(occluders):
        for i, (mx, my) in enumerate(mounts):
            inside = (abs(mx - x) <= a and abs(my - y) <= b) if kind == "box" else \
                math.hypot(mx - x, my - y) <= a
            if inside:
                raise ConfigError(f"config field occluders[{k}] ({kind} at ({x:g}, {y:g})) covers "
                                  f"the mount of camera {i} at ({mx:g}, {my:g}); move or shrink "
                                  "it, or move the camera")
