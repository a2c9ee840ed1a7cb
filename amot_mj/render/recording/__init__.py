"""Recordings: one self-contained ``.npz`` per rollout, read with ``allow_pickle=False``.

Format version 1. Index 0 of every per-step array is the state after ``reset``; index t >= 1 is
the state after control step t (T steps in all, so T + 1 rows):

===================  ==================  ===============================================
key                  shape / dtype       meaning
===================  ==================  ===============================================
format_version       () int64            1
xml                  () str              compiled MJCF; ``mujoco.MjModel.from_xml_string``
config_json          () str              resolved `amot_mj.Config` as JSON
method, preset       () str              who acted, on which preset
seed                 () int64            the episode's reset seed
camera_names         (n,) str            MuJoCo camera names (``rig{i}/cam{i}``)
target_names         (m,) str            mocap body names (``target{j}``)
qpos                 (T+1, nq) float64   joint positions
mocap_pos            (T+1, nmocap, 3)    target positions
ctrl                 (T+1, nu) float64   servo setpoints
actions              (T+1, n) int64      action that led to row t (-1 in row 0, and for a
                                         camera absent or failed by then)
assignment           (T+1, n, m) bool    coordinator assignment behind row t's action
has_assignment       () bool             False for methods without one (all False then)
coverage_matrix      (T+1, n, m) bool    camera i covers target j
vdm2c, m2c, coverage (T+1,) float64      the environment's metrics
cams_present         (T+1, n) bool       optional: the cameras there at row t (a failed one
                                         covers nothing); without it, every camera always
targets_present      (T+1, m) bool       optional: the targets there at row t
===================  ==================  ===============================================
"""

from __future__ import annotations

from amot_mj.render.recording.load import load_recording
from amot_mj.render.recording.mjcf import MJCF_LIMITS, MJCF_REFUSED, check_mjcf
from amot_mj.render.recording.recorder import Recorder, record_rollout
from amot_mj.render.recording.schema import (
    FORMAT_VERSION,
    KEYS,
    MAX_BYTES,
    MAX_MEMBERS,
    MAX_RATIO,
    MAX_TEXT_BYTES,
    METRIC_KEYS,
    NAMES,
    PER_STEP,
    SCALARS,
    SMALL_BYTES,
    SPEC,
    Recording,
    RecordingError,
)

__all__ = ["FORMAT_VERSION", "KEYS", "MAX_BYTES", "MAX_MEMBERS", "MAX_RATIO", "MAX_TEXT_BYTES",
           "METRIC_KEYS", "MJCF_LIMITS", "MJCF_REFUSED", "NAMES", "PER_STEP", "SCALARS",
           "SMALL_BYTES", "SPEC", "Recorder", "Recording", "RecordingError", "check_mjcf",
           "load_recording", "record_rollout"]
