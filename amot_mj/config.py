"""Configuration: one frozen, validated dataclass, loaded from YAML presets with overrides.

Every number of the design (docs/design.md) is a field here, never a constant in the code. A bad value
raises `ConfigError` (a ``ValueError``) naming the field, the value and what is allowed:

    cfg = load_config("n4m5", episode_steps=100)   # a preset name or a YAML path, then overrides
    cfg.to_dict()                                   # the resolved config (mounts filled in)
"""

from __future__ import annotations

import dataclasses
import json
import math
import numbers
import os
from collections.abc import Mapping
from dataclasses import dataclass, fields
from pathlib import Path
from typing import Any

from amot_mj.config_files import MAX_PATH_CHARS, check_config_path, read_yaml
from amot_mj.errors import ConfigError, UsageError
from amot_mj.layouts import LayoutSpec, layout_config, layout_spec, perimeter_mounts
from amot_mj.occluders import check_mounts, occluder_dict
from amot_mj.occluders import normalise as _occluders
from amot_mj.paths import is_plain_name
from amot_mj.values import real as _real

PRESET_DIR = Path(__file__).parent / "presets"
TABLE1_PRESETS = ("n4m5", "n4m6", "n4m7", "n6m5", "n6m6")  # the paper's Table I settings
OCCLUDER_PRESETS = ("n4m5-occ", "n6m6-occ")  # the same worlds with static occluders (ours)
ALL_PRESETS = TABLE1_PRESETS + OCCLUDER_PRESETS  # every shipped preset
_INT_FIELDS = frozenset({"n_cameras", "n_targets", "render_width", "render_height", "substeps",
                         "episode_steps", "coordinator_period", "max_executor_targets",
                         "camera_failures"})


# Smallest moment of inertia of a rig joint (kg m^2, the tilt axis of assets/rig.xml; tested). A
# servo of stiffness kp on it is stable while kp * timestep^2 / inertia < ~20 (BADQACC from 25;
# kp 500 at 0.005 s is 0.29); configs above STABILITY_LIMIT are refused.
RIG_MIN_INERTIA = 0.0433
STABILITY_LIMIT = 10.0


@dataclass(frozen=True)
class Config:
    """All settings of the world, the sensors, the rewards and the hierarchy.

    Angles are in degrees, lengths in metres (the paper's "units"); docs/design.md reads each.
    """

    name: str = "custom"
    # --- world ---
    n_cameras: int = 4  # n, cameras on the boundary
    n_targets: int = 5  # m, moving targets
    arena_size: float = 100.0  # the arena is [0, size]^2 on the ground plane z = 0
    camera_height: float = 50.0  # mount height of every camera
    mounts: tuple[tuple[float, float], ...] | None = None  # (x, y) per camera; None: perimeter rule
    # a distribution of layouts drawn at every reset (amot_mj.layouts): {n: [lo, hi], m: [lo, hi],
    # mounts: perimeter | random, spacing}; None: the fixed layout above
    layout: LayoutSpec | None = None
    # static occluders (beyond the paper): {kind: box, x, y, hx, hy, height} (half extents) or
    # {kind: pillar, x, y, radius, height}; they block camera-to-target lines of sight
    occluders: tuple = ()
    # --- optics ---
    fovy_deg: float = 33.75  # vertical field of view (MuJoCo camera fovy)
    fovx_deg: float = 60.0  # horizontal field of view (used by coverage; renders use the aspect)
    max_range: float = 70.0  # maximum viewing distance
    range_metric: str = "ground"  # "ground" (horizontal distance) or "euclidean"
    render_width: int = 640
    render_height: int = 336
    # --- pan-tilt rig ---
    pan_range_deg: tuple[float, float] = (-90.0, 90.0)  # pan, relative to the home direction
    tilt_range_deg: tuple[float, float] = (-85.0, -15.0)  # elevation of the optical axis
    step_deg: float = 5.0  # setpoint change of one action on one axis
    servo_kp: float = 500.0  # position-servo stiffness (N m / rad)
    # --- physics ---
    timestep: float = 0.005  # MuJoCo timestep (s)
    substeps: int = 10  # physics steps per control step
    # --- targets ---
    target_speed: float = 1.0  # metres per control step
    waypoint_margin: float = 5.0  # waypoints are drawn in [margin, size - margin]^2
    target_height: float = 1.8  # capsule height; the coverage point is its centre
    target_radius: float = 0.4
    # --- episodes ---
    episode_steps: int = 300  # control steps per episode (truncation; never terminated)
    # events (off at 0): per-step chances that a camera fails, a target leaves, one enters a free slot
    camera_failure_rate: float = 0.0
    target_leave_rate: float = 0.0
    target_enter_rate: float = 0.0
    # cameras that fail in every episode (distinct, present ones), each at a step uniform in
    # 1..episode_steps - 1: n6m6 with one camera failing is `camera_failures: 1`
    camera_failures: int = 0
    # --- hierarchy and rewards ---
    coordinator_period: int = 5  # control steps per coordinator decision
    max_executor_targets: int = 7  # K: executor models for k = 1..K (docs/design.md: the largest m)
    beta: float = 0.01  # executor's movement cost weight (eq. 3)
    executor_alpha: float = 1.0  # alpha_max of eq. 4-5 as a multiple of the half FoV
    executor_cover_bonus: float = 0.0  # beyond the paper: reward + this x share of its k covered
    no_cover_reward: float = -0.1  # coordinator reward when no target was covered (eq. 1b)
    camera_init: str = "home"  # MultiCameraEnv / CoordinatorEnv initial pose: "home" or "random"
    executor_init: str = "random"  # executor env's initial pose: "random" (grid) or "home"
    executor_mounts: str = "perimeter"  # executor env's mount: "perimeter" (uniform) or "config"
    # executor env's targets at reset: "anywhere", "coverable" (one grid pose covers them), "mixed"
    executor_targets: str = "anywhere"
    # --- reconstruction (beyond the paper; amot_mj/reconstruction.py) ---
    detector: str = "projection"  # "projection" (centre + pixel noise), "render" (segmentation
    # centroid, needs GL) or "none" (no reconstruction_error in infos)
    detector_noise_px: float = 1.0  # std of the projection detector's noise per pixel axis

    _RANGES = {
        "n_cameras": (2, 16),
        "n_targets": (1, 16),
        "arena_size": (1.0, 1e4),
        "camera_height": (0.5, 1e3),
        "fovy_deg": (1.0, 170.0),
        "fovx_deg": (1.0, 170.0),
        "max_range": (1.0, 1e5),
        "render_width": (16, 1920),  # the arena's offscreen buffer is 1920 x 1080
        "render_height": (16, 1080),
        "step_deg": (0.1, 45.0),
        "servo_kp": (1.0, 1e5),
        "timestep": (1e-4, 0.05),
        "substeps": (1, 1000),
        "target_speed": (0.0, 100.0),
        "waypoint_margin": (0.0, 1e3),
        "target_height": (0.1, 10.0),
        "target_radius": (0.01, 5.0),
        "episode_steps": (1, 1_000_000),
        "coordinator_period": (1, 1000),
        "max_executor_targets": (1, 16),  # as n_targets: a camera may be given every target
        "beta": (0.0, 10.0),
        "executor_alpha": (0.1, 3.0),
        "executor_cover_bonus": (0.0, 100.0),
        "no_cover_reward": (-10.0, 0.0),
        "detector_noise_px": (0.0, 100.0),
        "camera_failure_rate": (0.0, 1.0), "target_leave_rate": (0.0, 1.0),
        "camera_failures": (0, 16),
        "target_enter_rate": (0.0, 1.0),
    }
    _CHOICES = {
        "range_metric": ("ground", "euclidean"),
        "executor_init": ("random", "home"),
        "camera_init": ("home", "random"),
        "executor_mounts": ("perimeter", "config"),
        "executor_targets": ("anywhere", "coverable", "mixed"),
        "detector": ("projection", "render", "none"),
    }

    def __post_init__(self) -> None:
        known = {f.name for f in fields(self)}
        if not is_plain_name(self.name):
            raise ConfigError(f"config field name={self.name!r:.160} must be a plain name: 1 to "
                              "128 letters, digits, '.', '_' or '-', not '.' or '..' (it names "
                              "run folders and shipped policies)")
        for name, (lo, hi) in self._RANGES.items():
            value = getattr(self, name)
            want_int = name in _INT_FIELDS
            if isinstance(value, bool) or not isinstance(value, numbers.Real):
                raise ConfigError(f"config field {name}={value!r} must be a number in [{lo}, {hi}]")
            try:
                f = _real(value)
            except ValueError:
                raise ConfigError(f"config field {name} is out of range; allowed [{lo}, {hi}]") from None
            if want_int and not f.is_integer():
                raise ConfigError(f"config field {name}={value!r} must be an integer in [{lo}, {hi}]")
            if not (math.isfinite(f) and lo <= f <= hi):
                raise ConfigError(f"config field {name}={value!r} is out of range; allowed [{lo}, {hi}]")
            object.__setattr__(self, name, int(value) if want_int else float(value))
        for name, choices in self._CHOICES.items():
            if not isinstance(getattr(self, name), str) or getattr(self, name) not in choices:
                raise ConfigError(
                    f"config field {name}={getattr(self, name)!r} is not allowed; choose one of {choices}")
        for name in ("pan_range_deg", "tilt_range_deg"):
            value = getattr(self, name)
            try:
                if not isinstance(value, (list, tuple)):
                    raise TypeError("not a list")
                lo, hi = (_real(v) for v in value)
            except (TypeError, ValueError):
                raise ConfigError(f"config field {name}={value!r} must be a pair [low, high] in degrees") from None
            limit = (-180.0, 180.0) if name == "pan_range_deg" else (-90.0, 90.0)
            if not (limit[0] <= lo < hi <= limit[1]):
                raise ConfigError(
                    f"config field {name}={value!r} must satisfy {limit[0]} <= low < high <= {limit[1]}")
            for v in (lo, hi):
                if abs(v / self.step_deg - round(v / self.step_deg)) > 1e-9:
                    raise ConfigError(f"config field {name}={value!r}: both ends must be multiples of "
                                     f"step_deg={self.step_deg} so setpoints stay on the action grid")
            object.__setattr__(self, name, (lo, hi))
        if self.waypoint_margin * 2 >= self.arena_size:
            raise ConfigError(f"config field waypoint_margin={self.waypoint_margin} must be below "
                             f"arena_size / 2 = {self.arena_size / 2}")
        mounts = self.mounts
        if mounts is None:
            mounts = perimeter_mounts(self.n_cameras, self.arena_size)
        try:
            if not isinstance(mounts, (list, tuple)) or not all(isinstance(p, (list, tuple)) for p in mounts):
                raise TypeError("a list of [x, y] lists")
            mounts = tuple((_real(x), _real(y)) for x, y in mounts)
        except (TypeError, ValueError):
            raise ConfigError(f"config field mounts={self.mounts!r} must be a list of [x, y] pairs") from None
        if len(mounts) != self.n_cameras:
            raise ConfigError(f"config field mounts has {len(mounts)} entries; n_cameras={self.n_cameras} "
                             "needs one [x, y] per camera (or mounts: null for the perimeter rule)")
        size, tol = self.arena_size, 1e-6 * self.arena_size
        for x, y in mounts:
            if not (0 <= x <= size and 0 <= y <= size):
                raise ConfigError(f"config field mounts: ({x}, {y}) lies outside the arena "
                                 f"[0, {size}]^2")
            if min(x, y, size - x, size - y) > tol:
                raise ConfigError(f"config field mounts: ({x}, {y}) lies inside the arena; every "
                                 f"camera must sit on the boundary (x or y equal to 0 or "
                                 f"arena_size={size}), or use mounts: null for the perimeter rule")
        for a in range(len(mounts)):
            for b in range(a):
                if math.dist(mounts[a], mounts[b]) <= tol:
                    raise ConfigError(f"config field mounts: cameras {b} and {a} share the mount "
                                     f"{mounts[a]}; give each camera its own place")
        object.__setattr__(self, "mounts", mounts)
        object.__setattr__(self, "occluders", _occluders(self.occluders, self.arena_size))
        check_mounts(self.occluders, mounts)
        object.__setattr__(self, "layout", layout_spec(self.layout, self.arena_size))
        stiffness = self.servo_kp * self.timestep ** 2 / RIG_MIN_INERTIA
        if stiffness > STABILITY_LIMIT:
            raise ConfigError(
                f"config fields servo_kp={self.servo_kp} and timestep={self.timestep} make the "
                f"servo unstable: servo_kp * timestep^2 / {RIG_MIN_INERTIA} = {stiffness:.3g} "
                f"exceeds {STABILITY_LIMIT} (MuJoCo diverges near 20); lower servo_kp to at most "
                f"{STABILITY_LIMIT * RIG_MIN_INERTIA / self.timestep ** 2:.4g} or timestep to at "
                f"most {math.sqrt(STABILITY_LIMIT * RIG_MIN_INERTIA / self.servo_kp):.4g}")
        unknown = set(self.__dict__) - known
        assert not unknown, unknown

    # ---- derived quantities (radians) ----
    @property
    def half_fov(self) -> tuple[float, float]:
        """(horizontal, vertical) half field of view in radians."""
        return math.radians(self.fovx_deg) / 2, math.radians(self.fovy_deg) / 2

    @property
    def render_aspect(self) -> float:
        """Image aspect that makes MuJoCo's derived horizontal FoV equal fovx_deg."""
        return math.tan(math.radians(self.fovx_deg) / 2) / math.tan(math.radians(self.fovy_deg) / 2)

    @property
    def events(self) -> bool:
        """Whether cameras can fail or targets leave and enter during an episode."""
        return bool(self.camera_failure_rate or self.target_leave_rate or self.target_enter_rate
                    or self.camera_failures)

    @property
    def control_dt(self) -> float:
        """Seconds per control step: ``timestep * substeps``."""
        return self.timestep * self.substeps

    def to_dict(self) -> dict[str, Any]:
        """The config as a JSON-ready dict (tuples as lists, occluders as dicts).

        Returns:
            {field: value} of every field, mounts filled in, that `from_dict` reads back.
        """
        d = dataclasses.asdict(self)
        d["mounts"] = [list(m) for m in self.mounts]
        d["occluders"] = [occluder_dict(o) for o in self.occluders]
        d["pan_range_deg"] = list(self.pan_range_deg)
        d["tilt_range_deg"] = list(self.tilt_range_deg)
        if self.layout is not None:
            d["layout"] = {**d["layout"], "n": list(self.layout.n), "m": list(self.layout.m)}
        return d

    def to_json(self) -> str:
        """The config as JSON with sorted keys (the form written into runs and recordings).

        Returns:
            The JSON text of `Config.to_dict`, on one line; `from_json` reads it back.
        """
        return json.dumps(self.to_dict(), sort_keys=True)

    @property
    def mounts_from_rule(self) -> bool:
        """True when the mounts are those of the perimeter rule (``mounts: null``)."""
        return self.mounts == perimeter_mounts(self.n_cameras, self.arena_size)

    def replace(self, **overrides: Any) -> Config:
        """A copy with some fields changed.

        Args:
            **overrides: Fields to change, by name. Mounts that came from the perimeter rule are
                derived again (for a new arena_size or n_cameras) unless ``mounts`` is given.

        Returns:
            The new, validated config.
        """
        d = self.to_dict()
        if "mounts" not in overrides and self.mounts_from_rule:
            d["mounts"] = None
        return from_dict({**d, **overrides})


def from_dict(d: Mapping[str, Any]) -> Config:
    """Build a `Config` from a mapping of field: value.

    Args:
        d: The fields by name (lists where the config holds tuples are accepted).

    Returns:
        The validated config (ConfigError for a non-mapping, or an unknown or bad field).
    """
    if not isinstance(d, Mapping):
        raise ConfigError(f"a config must be a mapping of field: value, not {type(d).__name__} "
                          f"{d!r:.80}")
    known = {f.name for f in fields(Config)}
    unknown = sorted(set(d) - known)
    if unknown:
        from amot_mj.text import noun_for

        raise ConfigError(f"unknown config {noun_for(len(unknown), 'field')} {unknown}; known "
                          f"fields: {sorted(known)}")
    d = dict(d)
    for key in ("pan_range_deg", "tilt_range_deg"):
        if key in d and isinstance(d[key], list):
            d[key] = tuple(d[key])
    if d.get("mounts") is not None and isinstance(d["mounts"], list):
        d["mounts"] = tuple(tuple(m) if isinstance(m, (list, tuple)) else m for m in d["mounts"])
    return Config(**d)


def from_json(text: str) -> Config:
    """Build a `Config` from JSON text, as `Config.to_json` writes it.

    Args:
        text: The JSON of a mapping of field: value.

    Returns:
        The validated config (ConfigError where the text is not JSON of a valid config).
    """
    from amot_mj.errors import FileFormatError
    from amot_mj.io import parse_json

    try:
        d = parse_json(text, "config JSON", "give the config of a run or a recording")
    except FileFormatError as err:
        raise ConfigError(str(err)) from None
    return from_dict(d)


def load_config(preset: str | Path = "n4m5", **overrides: Any) -> Config:
    """Load a preset by name or a YAML file, then apply overrides.

    Args:
        preset: A preset's name (`n4m5 n4m6 n4m7 n6m5 n6m6`, `n4m5-occ n6m6-occ`), a layout's
            name (``n8m10``: the defaults with 8 cameras on the perimeter and 10 targets;
            ``n8m10-random``: a held-out layout's random mounts,
            `amot_mj.layouts.layout_config`) or the path
            of a YAML file of config fields (its ``name`` defaults to the file's stem).
        **overrides: Fields to change, by name (the file alone must be a valid config).

    Returns:
        The validated, frozen config.

    Raises:
        ConfigError: An unknown preset, a missing, empty or unreadable file, or a bad field.
        UsageError: ``preset`` is neither a str nor os.PathLike.
    """
    if isinstance(preset, bool) or not isinstance(preset, (str, os.PathLike)):
        raise UsageError(f"load_config: preset must be a str (a preset name or a YAML path) or "
                         f"os.PathLike, got {type(preset).__name__}")
    if len(str(preset)) > MAX_PATH_CHARS:
        raise ConfigError(f"preset {str(preset)[:40]!r}... is {len(str(preset))} characters "
                          f"long, more than the {MAX_PATH_CHARS} a path may have; use one of "
                          f"{ALL_PRESETS} or a path to a YAML file")
    named = None if str(preset) in ALL_PRESETS else layout_config(str(preset))
    if named is not None:  # a layout by name: the defaults with its cameras, targets and mounts
        base = from_dict(named)
        return base if not overrides else from_dict({**named, **overrides})
    path = Path(preset)
    if str(preset) in ALL_PRESETS:
        path = PRESET_DIR / f"{preset}.yaml"
    else:
        check_config_path(path, ALL_PRESETS)
        if path.suffix.lower() in (".yaml", ".yml") or os.sep in str(preset):
            if path.is_dir():
                raise ConfigError(f"config {str(preset)!r} is a folder; give a YAML file in it, or "
                                  f"one of the presets {ALL_PRESETS}")
            if not path.is_file():
                raise ConfigError(f"config file {str(preset)!r} does not exist (looked in "
                                  f"{path.resolve().parent}); check the path, or use one of the "
                                  f"presets {ALL_PRESETS}")
        elif not path.is_file():
            raise ConfigError(f"unknown preset {str(preset)!r}: use one of "
                              f"{ALL_PRESETS}, a layout name (n8m10: 8 cameras, 10 targets) or "
                              "a path to a YAML file")
    data = read_yaml(path)
    data.setdefault("name", path.stem)
    base = from_dict(data)  # the file alone must be a valid config: an override never hides a bad
    return base if not overrides else from_dict({**data, **overrides})  # value in it
