"""Run folders shared by every training script.

``runs/<run_name>/``::

    config.json          resolved environment config + training arguments (written once)
    tb/                  TensorBoard logs
    progress.csv         env_steps, wall_s, episode reward and VDM2C (for the Fig. 5 plot)
    checkpoints/latest.*, latest.json   the newest checkpoint (atomic), resumable
    best/policy.pt, best/policy.json, best/metrics.json   the best policy by periodic evaluation
    final/policy.pt, final/policy.json    the policy at the end of training
"""

from __future__ import annotations

import json
from pathlib import Path

from amot_mj.errors import AmotError
from amot_mj.io import atomic_write_json, atomic_write_text, read_json

__all__ = ["RunExistsError", "RunMismatchError", "atomic_write_text", "prepare_run",
           "read_latest"]


class RunMismatchError(AmotError, ValueError):
    """A resumed run or a loaded checkpoint disagrees with what was asked for."""


class RunExistsError(AmotError, FileExistsError):
    """A fresh run would overwrite an existing run folder."""


def read_latest(run_dir: Path) -> dict | None:
    """``checkpoints/latest.json`` (num_timesteps, wall_s), or None when there is none."""
    f = Path(run_dir) / "checkpoints" / "latest.json"
    if not f.is_file():
        return None
    d = read_json(f, "checkpoint record", ("num_timesteps", "wall_s"),
                  "delete the checkpoints/ folder to restart the run")
    if not all(isinstance(d[k], (int, float)) for k in ("num_timesteps", "wall_s")):
        raise RunMismatchError(f"checkpoint record {f}: num_timesteps and wall_s must be numbers")
    return d


def _without_new_defaults(saved: dict, meta: dict) -> dict:
    """``meta`` less the config fields that a run saved before they existed, where they hold
    their default value: such a field cannot have changed the run, so it does not block
    resuming it."""
    from amot_mj.config import Config

    cfg, old = meta.get("config"), saved.get("config")
    if not isinstance(cfg, dict) or not isinstance(old, dict):
        return meta
    defaults = json.loads(json.dumps(Config().to_dict()))
    new = {k for k in cfg if k not in old and k in defaults and cfg[k] == defaults[k]}
    return {**meta, "config": {k: v for k, v in cfg.items() if k not in new}} if new else meta


def prepare_run(run_dir: Path, meta: dict, resume: bool,
                checkpoint: str = "latest.zip") -> Path | None:
    """Create the run folder or check it for resuming. Returns the checkpoint to resume or None.

    ``meta`` is what defines the run (config and training arguments except step budgets); a
    resumed run must match it, and a fresh run refuses to overwrite an existing one.
    """
    run_dir = Path(run_dir)
    cfg_file = run_dir / "config.json"
    latest = run_dir / "checkpoints" / checkpoint
    if resume:
        if not cfg_file.is_file():
            raise RunMismatchError(f"--resume: {run_dir} has no config.json; start it without "
                                   "--resume")
        saved = read_json(cfg_file, "run config", (), "start a new run with another --run-name")
        meta = json.loads(json.dumps(meta))  # tuples -> lists, as saved
        meta = _without_new_defaults(saved, meta)
        diff = {k: (saved.get(k), meta.get(k)) for k in set(saved) | set(meta)
                if k not in ("total_steps",) and saved.get(k) != meta.get(k)}
        if diff:
            raise RunMismatchError(f"--resume: {run_dir} was started with other settings "
                                   f"(saved, asked): {diff}; resume with the same arguments")
        read_latest(run_dir)  # a damaged record fails now, not after training
        return latest if latest.is_file() else None
    if cfg_file.exists():
        raise RunExistsError(f"run folder {run_dir} exists; pass --resume to continue it or pick "
                             "another --run-name")
    atomic_write_json(cfg_file, meta, sort_keys=True)
    return None
