"""A recording's schema: its members and what each must be (`SPEC`), the limits a file is
read within, `RecordingError` and `Recording` (the format is in `amot_mj.render.recording`)."""

from __future__ import annotations

import io
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from amot_mj.errors import FileFormatError
from amot_mj.io import atomic_write_bytes
from amot_mj.metrics import step_metrics

FORMAT_VERSION = 1
SCALARS = ("format_version", "xml", "config_json", "method", "preset", "seed", "has_assignment")
NAMES = ("camera_names", "target_names")
METRIC_KEYS = step_metrics()  # every step metric of the registry (amot_mj.metrics), per step
PER_STEP = ("qpos", "mocap_pos", "ctrl", "actions", "assignment", "coverage_matrix") + METRIC_KEYS
KEYS = SCALARS + NAMES + PER_STEP
# optional per-step members (recordings of worlds where cameras fail or targets come and go;
# without them every camera and target is present at every step)
PRESENCE = ("cams_present", "targets_present")

# What every member must be: dtype kinds and number of dimensions ("U": str, "i": int,
# "f": float, "b": bool). Shapes are then checked against the config and the compiled XML.
SPEC = {"format_version": ("i", 0), "xml": ("U", 0), "config_json": ("U", 0), "method": ("U", 0),
        "preset": ("U", 0), "seed": ("i", 0), "has_assignment": ("b", 0),
        "camera_names": ("U", 1), "target_names": ("U", 1),
        "qpos": ("f", 2), "mocap_pos": ("f", 3), "ctrl": ("f", 2), "actions": ("i", 2),
        "assignment": ("b", 3), "coverage_matrix": ("b", 3),
        "cams_present": ("b", 2), "targets_present": ("b", 2),
        **{k: ("f", 1) for k in METRIC_KEYS}}
MAX_TEXT_BYTES = 4 * 2 ** 20  # the XML and config members (str, 4 bytes per character; the
# XML of the largest preset is about 30 kB, 120 kB stored)
MAX_BYTES = 2 * 2 ** 30  # all members together, decompressed (16 cameras, 16 targets and 10^6
# steps, the largest a config allows, are about 1.6 GB)
MAX_MEMBERS = 64
# Compression: a recording of real motion compresses 3-10x (measured 3.4-9.1); all-False
# assignment arrays reach ~260x alone. Beyond SMALL_BYTES decompressed, the file as a whole may
# compress at most MAX_RATIO times, so a small file cannot claim gigabytes (a zip bomb).
MAX_RATIO = 50
SMALL_BYTES = 16 * 2 ** 20


class RecordingError(FileFormatError):
    """A recording is missing, corrupt, truncated, or lacks what is needed."""


@dataclass
class Recording:
    """One recorded rollout, replayable without the code of the run.

    Row t of every per-step array is the state after control step t (row 0: after reset), T + 1 rows
    in all: ``qpos`` (T+1, nq), ``mocap_pos`` (T+1, m, 3) target positions in metres, ``ctrl`` (T+1,
    nu) joint setpoints in radians, ``actions`` (T+1, n) in 0..8 (-1 in row 0), ``assignment`` and
    ``coverage_matrix`` (T+1, n, m) bool, the metrics ``vdm2c``, ``m2c``, ``coverage`` (T+1,).
    ``xml`` and ``config_json`` are the model and config of the run, the names those of its cameras
    and targets; ``has_assignment`` tells whether the method assigned targets. ``cams_present``
    (T+1, n) and ``targets_present`` (T+1, m) bool, where recorded, say who was there at each
    step (a failed camera covers nothing and has action -1); None: everyone, always."""
    xml: str
    config_json: str
    method: str
    preset: str
    seed: int
    camera_names: list[str]
    target_names: list[str]
    qpos: np.ndarray
    mocap_pos: np.ndarray
    ctrl: np.ndarray
    actions: np.ndarray
    assignment: np.ndarray
    has_assignment: bool
    coverage_matrix: np.ndarray
    vdm2c: np.ndarray
    m2c: np.ndarray
    coverage: np.ndarray
    format_version: int = FORMAT_VERSION
    cams_present: np.ndarray | None = None
    targets_present: np.ndarray | None = None

    @property
    def steps(self) -> int:
        """Number of control steps T (rows are 0..T)."""
        return len(self.qpos) - 1

    def save(self, path: str | Path) -> Path:
        """Write the recording atomically (no stray temporary file, even on failure).

        Args:
            path: The ``.npz`` file to write (its folders are made where missing).

        Returns:
            The path written.

        Raises:
            RecordingError: ``path`` is a directory.
        """
        arrays = {k: np.asarray(getattr(self, k)) for k in KEYS}
        arrays.update({k: np.asarray(getattr(self, k), dtype=bool) for k in PRESENCE
                       if getattr(self, k) is not None})
        buf = io.BytesIO()
        np.savez_compressed(buf, **arrays)
        try:
            return atomic_write_bytes(path, buf.getvalue())
        except FileFormatError as err:
            raise RecordingError(str(err)) from None
