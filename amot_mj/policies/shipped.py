"""Find the shipped policy trained for a configuration, by what it was trained for.

A shipped policy folder (``assets/policies/<method>/<preset>/``) records the configuration it was
trained with. `find_shipped` returns the folder whose saved configuration agrees with the
environment's on every field in `TRAINED_FOR` (what the networks' inputs and outputs mean), so a
user's YAML file that changes only, say, the detector noise or the episode length uses the policy
of its preset, whatever the file is called. The folder named like the config is tried first. No
match: `PolicyLoadError` naming the closest policy and the fields that differ.
"""

from __future__ import annotations

import dataclasses
import json
import sys
from pathlib import Path

from amot_mj.assets import assets_dir
from amot_mj.config import Config
from amot_mj.errors import MissingFileError, UsageError
from amot_mj.policies.io import PolicyLoadError

# What a policy was trained for: cameras and targets, where the cameras stand, their optics and
# action set, the world's geometry and what blocks the view.
TRAINED_FOR = ("n_cameras", "n_targets", "mounts", "fovx_deg", "fovy_deg", "max_range",
               "range_metric", "step_deg", "pan_range_deg", "tilt_range_deg", "arena_size",
               "camera_height", "occluders")
# ... and, for a hierarchy, how often its coordinator decides.
FIELDS = {"hrl": TRAINED_FOR + ("coordinator_period",)}
# Where each method's folder records its training config: (file, key holding the config).
DESCRIPTION = {"hrl": ("config.json", "config"), "mappo": ("policy.json", "config"),
               "mappo_bc": ("policy.json", "config"), "maddpg": ("policy.json", "config")}
TRAIN_HINT = {"hrl": "amot-mj train-coordinator", "mappo": "amot-mj train-marl --algo mappo",
              "mappo_bc": "amot-mj train-marl --algo mappo --bc-steps 140000",
              "maddpg": "amot-mj train-marl --algo maddpg"}


def _defaults() -> dict:
    """Config defaults, for fields a policy saved before they existed (as JSON values)."""
    out = {}
    for f in dataclasses.fields(Config):
        if f.default is not dataclasses.MISSING:
            out[f.name] = f.default
        elif f.default_factory is not dataclasses.MISSING:
            out[f.name] = f.default_factory()
    return json.loads(json.dumps(out, default=list))


def _saved_config(folder: Path, method: str) -> dict | None:
    name, key = DESCRIPTION[method]
    from amot_mj.io import read_json

    try:
        saved = read_json(folder / name, "policy description").get(key)
    except ValueError:
        return None  # not a policy folder (or a broken one: loading it names the problem)
    return saved if isinstance(saved, dict) else None


def differences(saved: dict, cfg: Config, fields=TRAINED_FOR) -> dict[str, tuple]:
    """Where a saved training config and a config differ.

    Args:
        saved: The config a policy was trained with, as saved (JSON values); a field it lacks
            counts as the config's default (it was saved before the field existed).
        cfg: The config to compare with.
        fields: The fields compared (default `TRAINED_FOR`).

    Returns:
        ``{field: (saved value, config value)}`` for the fields where they differ; empty when
        they agree.
    """
    mine, defaults = json.loads(json.dumps(cfg.to_dict())), _defaults()
    return {f: (saved.get(f, defaults.get(f)), mine.get(f)) for f in fields
            if saved.get(f, defaults.get(f)) != mine.get(f)}


def find_shipped(method: str, cfg: Config) -> Path:
    """The folder of the ``method`` policy shipped for ``cfg``'s settings (see module doc).

    Args:
        method: The method: ``"hrl"``, ``"mappo"``, ``"mappo_bc"`` or ``"maddpg"``.
        cfg: The config whose `TRAINED_FOR` fields (and, for ``"hrl"``, ``coordinator_period``)
            the policy must have been trained with; the folder named like it is tried first.

    Returns:
        The shipped policy folder (``assets/policies/<method>/<preset>/``). One named otherwise
        than ``cfg`` is announced on stderr.

    Raises:
        UsageError: ``method`` is not one policies are shipped for (`DESCRIPTION`).
        MissingFileError: No policy of ``method`` is shipped (a FileNotFoundError).
        PolicyLoadError: None was trained for ``cfg``; it names the closest shipped policy and
            the fields that differ.
    """
    if method not in DESCRIPTION:
        raise UsageError(f"no shipped policies for method {method!r}; "
                         f"shipped: {sorted(DESCRIPTION)}")
    root = assets_dir() / "policies" / method
    folders = sorted(p for p in root.iterdir() if p.is_dir()) if root.is_dir() else []
    folders.sort(key=lambda p: p.name != cfg.name)  # the config's namesake first
    fields = FIELDS.get(method, TRAINED_FOR)
    closest = None
    for folder in folders:
        saved = _saved_config(folder, method)
        if saved is None:
            continue
        diff = differences(saved, cfg, fields)
        if not diff:
            if folder.name != cfg.name:
                print(f"using the {method} policy shipped for {folder.name}: trained for the "
                      f"same cameras, targets, mounts, optics, actions and occluders as "
                      f"{cfg.name!r}", file=sys.stderr)
            return folder
        if closest is None or len(diff) < len(closest[1]):
            closest = (folder.name, diff)
    hint = f"train one with {TRAIN_HINT[method]}, or pass path= (--path) to a run of your own"
    if closest is None:
        raise MissingFileError(f"no {method} policy is shipped in {root}; {hint}")
    what = "; ".join(f"{f} (saved {a}, yours {b})" for f, (a, b) in closest[1].items())
    raise PolicyLoadError(f"no shipped {method} policy was trained for the settings of "
                          f"{cfg.name!r}; the closest, {closest[0]}, differs in {what}; {hint}")


def generalist_folders(folder: str) -> list[Path]:
    """The shipped generalists under ``assets/policies/<folder>/``, in the order a loader tries
    them: those a frozen sweep shipped first (SHIPPED.json's ``generalists`` entry names its
    ``sweep``), then the others (development runs), each group by name.

    Args:
        folder: The method's generalist folder (``hrl_generalist``, ``mappo_generalist``,
            ``mappo_bc_generalist``).

    Returns:
        The policy folders; [] where none is shipped.
    """
    root = assets_dir() / "policies" / folder
    if not root.is_dir():
        return []
    from amot_mj.errors import FileFormatError
    from amot_mj.io import read_json

    try:
        record = read_json(assets_dir() / "policies" / "SHIPPED.json", "shipped-policies record")
        gens = record.get("generalists", {})
    except (OSError, FileFormatError, MissingFileError):  # no record: every folder by name
        gens = {}
    if not isinstance(gens, dict):
        gens = {}

    def from_sweep(p: Path) -> bool:
        rec = gens.get(f"{folder}/{p.name}")
        return isinstance(rec, dict) and bool(rec.get("sweep"))
    return sorted((p for p in root.iterdir() if p.is_dir()),
                  key=lambda p: (not from_sweep(p), p.name))
