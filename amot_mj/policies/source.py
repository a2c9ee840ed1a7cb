"""What a policy acts with, as the evaluation reports it (`Policy.source`): the shipped file and
the training seed it came from (``assets/policies/SHIPPED.json``), the folder the user gave, or a
rule with no learned policy."""

from __future__ import annotations

import os
from pathlib import Path

from amot_mj.assets import assets_dir
from amot_mj.io import read_json


def rule(what: str = "a rule") -> dict:
    """The source of a method that learns nothing (``what``: how it decides)."""
    return {"kind": "rule", "text": f"{what}, no learned policy"}


def _policies_root() -> Path:
    return (assets_dir() / "policies").resolve()


def shown(path: Path) -> str:
    """``path`` as the output names it: under the shipped policies relative to the assets
    folder (``policies/hrl/n4m5/coordinator.pt``), else as it is."""
    try:
        return str(Path("policies") / Path(path).resolve().relative_to(_policies_root()))
    except ValueError:
        return os.path.normpath(str(path))


def shipped_record(folder: Path) -> dict | None:
    """``{"sweep", "training_seed"}`` of a shipped folder ``policies/<method>/<name>`` from
    ``SHIPPED.json``, or None where it is not recorded there."""
    try:
        rel = Path(folder).resolve().relative_to(_policies_root())
        data = read_json(_policies_root() / "SHIPPED.json", "shipped policies' record")
    except (ValueError, OSError):
        return None
    key = "/".join(rel.parts[:2])
    for sweep in (data.get("sweeps") or {}).values() if isinstance(data, dict) else ():
        seeds = sweep.get("seeds") or {}
        if key in seeds:
            return {"sweep": sweep.get("sweep"), "training_seed": seeds[key]}
    return None


def _saved_seed(folder: Path) -> int | None:
    """The training seed a run or policy folder records (``config.json``'s ``seed``, or its
    ``hp.seed`` as a MAPPO or MADDPG run records it)."""
    for f in (folder / "config.json", folder.parent / "config.json"):
        try:
            record = read_json(f, "run record")
        except ValueError:  # missing, unreadable, not JSON, too large or deep: it names no seed
            continue
        hp = record.get("hp")
        seed = record.get("seed", hp.get("seed") if isinstance(hp, dict) else None)
        if isinstance(seed, int) and not isinstance(seed, bool):
            return seed
    return None


def learned(weights: Path, given=None, executors: Path | None = None) -> dict:
    """The source of a trained policy: its weights file ``weights`` (and its ``executors``
    folder for a hierarchy), loaded from the folder ``given`` by the user, or shipped when
    ``given`` is None."""
    weights = Path(weights)
    folder = weights.parent
    while folder.name in ("best", "final"):  # a run's checkpoint: the run folder holds its seed
        folder = folder.parent
    out = {"kind": "shipped" if given is None else "path", "file": shown(weights)}
    record = shipped_record(folder) if given is None else None
    if given is not None:
        out["path"] = str(given)
    out["training_seed"] = record["training_seed"] if record else _saved_seed(folder)
    if record:
        out["sweep"] = record["sweep"]
    if executors is not None:
        out["executors"] = shown(executors)
    where = (f"the policy shipped for {folder.name}" if given is None
             else f"the policy from --path {given}")
    seed = out["training_seed"]
    text = f"{where}: {out['file']}, training seed {'unknown' if seed is None else seed}"
    if record:
        text += f" (sweep {record['sweep']})"
    if executors is not None:
        text += f"; executors {out['executors']}"
    out["text"] = text
    return out


def executors_only(folder: Path, given=None, assigner: str = "the Oracle's assignment") -> dict:
    """The source of a diagnostic that drives trained executors from ``folder`` (shipped when
    ``given`` is None) with a rule's assignment."""
    out = {"kind": "shipped" if given is None else "path", "executors": shown(folder)}
    if given is not None:
        out["path"] = str(given)
    out["text"] = (f"{assigner} (a rule) with the trained executors "
                   f"{'shipped in ' if given is None else 'from --path '}{out['executors']}")
    return out
