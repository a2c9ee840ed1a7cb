"""A run folder's learning curves, read back: ``progress.csv`` (one row per training episode,
`amot_mj.runtime.progress`), ``validation.csv`` (one row per validation of a MARL run) and
``best/metrics.json`` (the best validation of an SB3 run), and the rolling mean that smooths
them. `amot-mj plot` and ``scripts/plot_curves.py`` draw them."""

from __future__ import annotations

import csv
from pathlib import Path

import numpy as np

from amot_mj.errors import FileFormatError
from amot_mj.io import read_json


def _rows(path: Path, columns: tuple[str, ...], what: str) -> dict[str, np.ndarray] | None:
    """The float columns of a CSV log, or None for a log with no rows yet."""
    try:
        with open(path, newline="") as f:
            rows = list(csv.DictReader(f))
        if not rows:
            return None
        return {c: np.array([float(r[c]) for r in rows]) for c in columns}
    except (KeyError, ValueError, TypeError, csv.Error, UnicodeDecodeError) as err:
        raise FileFormatError(f"{what} {path} is malformed ({type(err).__name__}: {err}); "
                              f"it must have the columns {', '.join(columns)}") from None


def read_progress(run: Path):
    """``(env_steps, episode_reward, episode_vdm2c)`` arrays of ``run/progress.csv``, or None
    when it has no rows yet."""
    cols = ("env_steps", "episode_reward", "episode_vdm2c")
    data = _rows(Path(run) / "progress.csv", cols, "progress log")
    return None if data is None else tuple(data[c] for c in cols)


def read_validation(run: Path):
    """``(env_steps, vdm2c)`` of the run's validations: every row of ``validation.csv`` (MARL
    runs), else the best one of ``best/metrics.json`` (SB3 runs: ``num_timesteps`` and its
    ``vdm2c``); None when the run has neither."""
    run = Path(run)
    if (run / "validation.csv").is_file():
        data = _rows(run / "validation.csv", ("env_steps", "val_vdm2c"), "validation log")
        return None if data is None else (data["env_steps"], data["val_vdm2c"])
    if (run / "best" / "metrics.json").is_file():
        m = read_json(run / "best" / "metrics.json", "best validation", ("num_timesteps",))
        if isinstance(m.get("vdm2c"), (int, float)):
            return np.array([float(m["num_timesteps"])]), np.array([float(m["vdm2c"])])
    return None


def rolling(v, k: int) -> np.ndarray:
    """Rolling mean of ``v`` over ``k`` values (over the values so far for the first k - 1)."""
    v = np.asarray(v, dtype=float)
    if len(v) < k:
        return np.cumsum(v) / np.arange(1, len(v) + 1) if len(v) else v
    c = np.cumsum(np.insert(v, 0, 0.0))
    return np.concatenate([c[1:k] / np.arange(1, k), (c[k:] - c[:-k]) / k])
