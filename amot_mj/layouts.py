"""Layouts as data: where the cameras are mounted and how many cameras and targets a world has.

A layout is ``(n, m, mounts)``: n cameras on the boundary at ``mounts`` ((n, 2) ground points)
and m targets. A preset has one fixed layout (its ``n_cameras``, ``n_targets`` and ``mounts``); a
config's ``layout`` field gives a distribution instead (`LayoutSpec`):

```python
load_config("n4m5", layout={"n": [3, 8], "m": [3, 10], "mounts": "random"})
```

and every reset draws its world's layout from the reset's own generator (`sample_layout`), so the
same seed gives the same layout. ``mounts: perimeter`` places camera i at arc length
(i + 0.5) x perimeter / n (`perimeter_mounts`, the presets' rule); ``random`` draws each mount
uniformly on the boundary, at least ``spacing`` metres from every other.

The layout split: the (n, m) of `HELD_OUT_LAYOUTS` (n5m6, n8m10, n3m4) are evaluated zero-shot
and never trained on. `sample_layout` never draws one (every distribution excludes them), and
the trainers refuse a config whose fixed layout is one (`check_training_layout`).
`TRAINING_LAYOUTS` is the training distribution (n in 3..8, m in 3..10); the five Table I
presets lie in it, and so do the `DEVELOPMENT_LAYOUTS` (n3m6, n7m9, n8m5) that a generalist is
developed on beside the presets, so that no development choice reads a held-out layout.
"""

from __future__ import annotations

import math
import numbers
import re
from collections.abc import Mapping
from dataclasses import dataclass

import numpy as np

from amot_mj.errors import ConfigError
from amot_mj.text import noun_for, plural

__all__ = ["DEVELOPMENT_LAYOUTS", "HELD_OUT_LAYOUTS", "LAYOUT_NAME", "MOUNT_RULES",
           "TRAINING_LAYOUTS", "TRAINING_NAME", "Layout", "LayoutSpec", "check_training_layout", "held_out",
           "held_out_layouts", "layout_config", "layout_spec", "layout_split", "named_layouts",
           "perimeter_mounts", "perimeter_point", "random_mounts", "sample_layout"]

MOUNT_RULES = ("perimeter", "random", "either")  # either: each draw one of the two, evenly
MAX_CAMERAS, MAX_TARGETS = 16, 16  # as the config's n_cameras and n_targets
MOUNT_TRIES = 1000  # rejection draws of one random mount before the spacing is called impossible
HELD_OUT_LAYOUTS = ((5, 6), (8, 10), (3, 4))  # (n, m): zero-shot only, never trained on
TRAINING_LAYOUTS = {"n": [3, 8], "m": [3, 10]}  # the training distribution's ranges
TRAINING_NAME = "train-layouts"  # the config name of the training distribution, either mounts
# (n, m) of the training distribution, besides the presets, that development choices are made on
DEVELOPMENT_LAYOUTS = ((3, 6), (7, 9), (8, 5))


def held_out(n: int, m: int) -> bool:
    """Whether a layout of n cameras and m targets is held out (`HELD_OUT_LAYOUTS`).

    Args:
        n: The number of cameras.
        m: The number of targets.

    Returns:
        True for a held-out (n, m).
    """
    return (int(n), int(m)) in HELD_OUT_LAYOUTS


def check_training_layout(cfg, what: str = "a training") -> None:
    """Refuse to train on a held-out layout.

    Args:
        cfg: The `amot_mj.config.Config` a trainer would train on: its fixed layout
            (``n_cameras``, ``n_targets``), or its layout distribution (which never draws a
            held-out layout).
        what: What is refused, for the message.

    Raises:
        ConfigError: The fixed layout is held out.
    """
    if cfg.layout is None and held_out(cfg.n_cameras, cfg.n_targets):
        raise ConfigError(f"{what} on n{cfg.n_cameras}m{cfg.n_targets} is refused: it is a "
                          f"held-out layout (amot_mj.layouts.HELD_OUT_LAYOUTS), evaluated "
                          "zero-shot and never trained on; train on another layout or a layout "
                          "distribution")


def perimeter_point(s: float, size: float) -> tuple[float, float]:
    """The boundary point at arc length s, counter-clockwise from corner (0, 0).

    Args:
        s: The arc length in metres along the boundary; it wraps around every ``4 * size``.
        size: The arena's side in metres; the boundary is that of [0, size]^2.

    Returns:
        (x, y) on the boundary, in metres.
    """
    side, t = divmod(s, size)
    return [(t, 0.0), (size, t), (size - t, size), (0.0, size - t)][int(side) % 4]


def perimeter_mounts(n: int, size: float) -> tuple[tuple[float, float], ...]:
    """Mount i at arc length (i + 0.5) * perimeter / n, counter-clockwise from corner (0, 0).

    Args:
        n: The number of cameras.
        size: The arena's side in metres.

    Returns:
        n (x, y) mounts in metres, rounded to 9 decimals and kept within [0, size].
    """
    points = (perimeter_point((i + 0.5) * 4.0 * size / n, size) for i in range(n))
    # rounded to 9 decimals, then clipped so that rounding never pushes a mount off the arena
    return tuple((min(max(round(x, 9), 0.0), size), min(max(round(y, 9), 0.0), size))
                 for x, y in points)


def random_mounts(rng: np.random.Generator, n: int, size: float,
                  spacing: float) -> tuple[tuple[float, float], ...]:
    """n mounts uniform on the boundary, each at least ``spacing`` metres from the others
    (rejection sampling, in camera order).

    Args:
        rng: The generator the arc lengths are drawn from, one uniform number per try.
        n: The number of cameras.
        size: The arena's side in metres.
        spacing: The smallest straight-line distance in metres between two mounts.

    Returns:
        n (x, y) mounts in metres.

    Raises:
        ConfigError: `MOUNT_TRIES` draws find no place for a camera.
    """
    out: list[tuple[float, float]] = []
    for i in range(n):
        for _ in range(MOUNT_TRIES):
            p = perimeter_point(float(rng.uniform(0.0, 4.0 * size)), size)
            if all(math.dist(p, q) >= spacing for q in out):
                out.append(p)
                break
        else:
            raise ConfigError(f"layout: no place for camera {i} at least spacing={spacing} m "
                              f"from the other {i} in {MOUNT_TRIES} draws; lower layout.spacing "
                              f"or layout.n")
    return tuple(out)


@dataclass(frozen=True)
class LayoutSpec:
    """A distribution of layouts: n in ``n[0]..n[1]``, m in ``m[0]..m[1]`` (uniform integers),
    mounts by ``mounts`` (``"perimeter"``, ``"random"``, at least ``spacing`` metres apart, or
    ``"either"``: each draw takes one of the two rules with probability 1/2)."""

    n: tuple[int, int]
    m: tuple[int, int]
    mounts: str = "perimeter"
    spacing: float = 5.0

    @property
    def capacity(self) -> tuple[int, int]:
        """(cameras, targets) of the largest layout: the size a World is built for."""
        return self.n[1], self.m[1]


@dataclass(frozen=True)
class Layout:
    """One world's layout: ``n`` cameras at ``mounts`` ((n, 2) tuple) and ``m`` targets."""

    n: int
    m: int
    mounts: tuple[tuple[float, float], ...]


def _int_range(d: Mapping, key: str, lo: int, hi: int) -> tuple[int, int]:
    value = d.get(key)
    ok = (isinstance(value, (list, tuple)) and len(value) == 2
          and all(isinstance(v, numbers.Integral) and not isinstance(v, bool) for v in value))
    if not ok or not lo <= value[0] <= value[1] <= hi:
        raise ConfigError(f"config field layout.{key}={value!r:.80} must be a pair [low, high] of "
                          f"integers with {lo} <= low <= high <= {hi}")
    return int(value[0]), int(value[1])


def layout_spec(value, arena_size: float) -> LayoutSpec | None:
    """The config's ``layout`` field normalised.

    Args:
        value: None (the config's own fixed layout), a `LayoutSpec` (kept as it is), or a
            mapping ``{n: [lo, hi], m: [lo, hi], mounts: perimeter | random | either, spacing:
            metres}``
            (``mounts`` and ``spacing`` optional: ``perimeter`` and 5.0); n within 2..16, m within
            1..16.
        arena_size: The arena's side in metres: ``spacing`` must lie in [0, arena_size], and for
            ``random`` mounts the largest n, ``spacing`` apart, must fit on the boundary.

    Returns:
        None, or the `LayoutSpec`.

    Raises:
        ConfigError: A bad or unknown key, named.
    """
    if value is None or isinstance(value, LayoutSpec):
        return value
    if not isinstance(value, Mapping):
        raise ConfigError(f"config field layout={value!r:.80} must be null or a mapping "
                          "{n: [low, high], m: [low, high], mounts: perimeter|random, spacing}")
    unknown = sorted(set(value) - {"n", "m", "mounts", "spacing"})
    if unknown:
        raise ConfigError(f"config field layout has unknown {noun_for(len(unknown), 'key')} "
                          f"{unknown}; known: n, m, "
                          "mounts, spacing")
    n, m = _int_range(value, "n", 2, MAX_CAMERAS), _int_range(value, "m", 1, MAX_TARGETS)
    mounts = value.get("mounts", "perimeter")
    if mounts not in MOUNT_RULES:
        raise ConfigError(f"config field layout.mounts={mounts!r:.80} is not one of {MOUNT_RULES}")
    spacing = value.get("spacing", 5.0)
    if isinstance(spacing, bool) or not isinstance(spacing, numbers.Real) \
            or not 0.0 <= spacing <= arena_size:
        raise ConfigError(f"config field layout.spacing={spacing!r:.80} must be a number of "
                          f"metres in [0, arena_size={arena_size}]")
    spec = LayoutSpec(n, m, mounts, float(spacing))
    if not _pairs(spec):
        raise ConfigError(f"config field layout: every (n, m) of n {list(n)} and m {list(m)} is a "
                          "held-out layout (amot_mj.layouts.HELD_OUT_LAYOUTS), which no "
                          "distribution draws; widen the ranges")
    if mounts != "perimeter" and n[1] * spacing > 4.0 * arena_size:
        raise ConfigError(f"config field layout: {plural(n[1], 'camera')} cannot sit {spacing} m "
                          f"apart on a boundary of {4.0 * arena_size} m; lower layout.spacing")
    return spec


def _pairs(spec: LayoutSpec) -> list[tuple[int, int]]:
    return [(n, m) for n in range(spec.n[0], spec.n[1] + 1) for m in range(spec.m[0], spec.m[1] + 1)
            if not held_out(n, m)]


def sample_layout(spec: LayoutSpec, rng: np.random.Generator, arena_size: float) -> Layout:
    """One layout of ``spec`` from ``rng``: (n, m) uniform over the spec's pairs that are not
    held out (`HELD_OUT_LAYOUTS`), then the mounts (``either`` draws its rule, and random mounts
    their places, from ``rng`` too).

    Args:
        spec: The distribution of layouts.
        rng: The reset's generator.
        arena_size: The arena's side in metres.

    Returns:
        The drawn `Layout`.

    Raises:
        ConfigError: Random mounts find no place for a camera (`random_mounts`).
    """
    pairs = _pairs(spec)
    n, m = pairs[int(rng.integers(len(pairs)))]  # uniform over the (n, m) that are not held out
    rule = spec.mounts
    if rule == "either":
        rule = "random" if rng.random() < 0.5 else "perimeter"
    if rule == "perimeter":
        mounts = perimeter_mounts(n, arena_size)
    else:
        mounts = random_mounts(rng, n, arena_size, spec.spacing)
    return Layout(n, m, mounts)


def held_out_layouts(arena_size: float = 100.0, spacing: float = 5.0) -> dict[str, Layout]:
    """The six held-out layouts of the zero-shot evaluation: each (n, m) of `HELD_OUT_LAYOUTS`
    with perimeter mounts (``n5m6``) and with random mounts (``n5m6-random``), drawn from the
    held-out mount stream (`amot_mj.seeds.LAYOUT_MOUNTS`, which nothing else reads).

    Args:
        arena_size: The arena's side in metres.
        spacing: The random mounts' least distance in metres.

    Returns:
        {name: `Layout`}, the same on every call.
    """
    from amot_mj.seeds import LAYOUT_MOUNTS

    out = {}
    for i, (n, m) in enumerate(HELD_OUT_LAYOUTS):
        out[f"n{n}m{m}"] = Layout(n, m, perimeter_mounts(n, arena_size))
        rng = np.random.default_rng(LAYOUT_MOUNTS.start + i)
        out[f"n{n}m{m}-random"] = Layout(n, m, random_mounts(rng, n, arena_size, spacing))
    return out


def layout_split(n: int, m: int) -> str:
    """Which part of the layout split a layout of n cameras and m targets lies in.

    Args:
        n: The cameras.
        m: The targets.

    Returns:
        ``"held-out"`` (`HELD_OUT_LAYOUTS`), ``"development"`` (`DEVELOPMENT_LAYOUTS`),
        ``"training"`` (inside `TRAINING_LAYOUTS`' ranges) or ``"outside"`` (none of them).
    """
    if held_out(n, m):
        return "held-out"
    if (n, m) in DEVELOPMENT_LAYOUTS:
        return "development"
    (n_lo, n_hi), (m_lo, m_hi) = TRAINING_LAYOUTS["n"], TRAINING_LAYOUTS["m"]
    return "training" if n_lo <= n <= n_hi and m_lo <= m <= m_hi else "outside"


def named_layouts(presets: tuple[str, ...] = ()) -> list[tuple[str, int, int, str, str]]:
    """Every layout with a name of its own: the presets given, the development layouts and the
    held-out layouts, with perimeter and with random mounts (any other ``n<N>m<M>`` is a layout
    too, with perimeter mounts: `layout_config`).

    Args:
        presets: Preset names that are layout names (``amot_mj.config.TABLE1_PRESETS``), first.

    Returns:
        (name, n, m, mount rule, split (`layout_split`)) of each, in that order.
    """
    pairs = [tuple(map(int, LAYOUT_NAME.fullmatch(p).group(1, 2))) for p in presets]
    pairs += [*DEVELOPMENT_LAYOUTS, *HELD_OUT_LAYOUTS]
    out = [(f"n{n}m{m}", n, m, "perimeter", layout_split(n, m)) for n, m in pairs]
    out += [(f"n{n}m{m}-random", n, m, "random", "held-out") for n, m in HELD_OUT_LAYOUTS]
    return out


LAYOUT_NAME = re.compile(r"n([1-9][0-9]?)m([1-9][0-9]?)(-random)?")  # n8m10, n5m6-random


def layout_config(name: str) -> dict | None:
    """The config fields of a layout given by name: ``n<N>m<M>`` is the defaults with N cameras
    (perimeter mounts) and M targets, as the presets are; ``n<N>m<M>-random`` is a held-out
    layout with its random mounts (`held_out_layouts`); `TRAINING_NAME` (``train-layouts``) is
    the training distribution, `TRAINING_LAYOUTS` with either mount rule, a new layout at every
    reset. `amot_mj.config.load_config` reads a shipped preset's name from its file first.

    Args:
        name: The name.

    Returns:
        {field: value} with ``name``, ``n_cameras``, ``n_targets`` and ``mounts`` (the training
        distribution: ``name`` and ``layout``); None where ``name`` is not a layout name.

    Raises:
        ConfigError: ``n<N>m<M>-random`` for a layout that is not held out (random mounts are
            drawn for the held-out layouts only).
    """
    if name == TRAINING_NAME:
        return {"name": name, "layout": {**TRAINING_LAYOUTS, "mounts": "either"}}
    match = LAYOUT_NAME.fullmatch(name)
    if match is None:
        return None
    n, m = int(match.group(1)), int(match.group(2))
    mounts = None
    if match.group(3):
        layouts = held_out_layouts()
        if name not in layouts:
            known = ", ".join(f"n{a}m{b}-random" for a, b in HELD_OUT_LAYOUTS)
            raise ConfigError(f"layout {name!r} has no random mounts: those are drawn for the "
                              f"held-out layouts only ({known}); use n{n}m{m} (perimeter mounts) "
                              "or give mounts with --set mounts=...")
        mounts = [list(p) for p in layouts[name].mounts]
    return {"name": name, "n_cameras": n, "n_targets": m, "mounts": mounts}
