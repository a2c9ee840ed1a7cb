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
actions              (T+1, n) int64      action that led to row t (-1 in row 0)
assignment           (T+1, n, m) bool    coordinator assignment behind row t's action
has_assignment       () bool             False for methods without one (all False then)
coverage_matrix      (T+1, n, m) bool    camera i covers target j
vdm2c, m2c, coverage (T+1,) float64      the environment's metrics
===================  ==================  ===============================================
"""

from __future__ import annotations

import io
import zipfile
from dataclasses import dataclass
from pathlib import Path

import numpy as np

FORMAT_VERSION = 1
SCALARS = ("format_version", "xml", "config_json", "method", "preset", "seed", "has_assignment")
NAMES = ("camera_names", "target_names")
PER_STEP = ("qpos", "mocap_pos", "ctrl", "actions", "assignment", "coverage_matrix", "vdm2c",
            "m2c", "coverage")
KEYS = SCALARS + NAMES + PER_STEP


class RecordingError(ValueError):
    """A recording is missing, corrupt, truncated, or lacks what is needed."""


@dataclass
class Recording:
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

    @property
    def steps(self) -> int:
        """Number of control steps T (rows are 0..T)."""
        return len(self.qpos) - 1

    def save(self, path: str | Path) -> Path:
        path = Path(path)
        path.parent.mkdir(parents=True, exist_ok=True)
        arrays = {k: np.asarray(getattr(self, k)) for k in KEYS}
        buf = io.BytesIO()
        np.savez_compressed(buf, **arrays)
        tmp = path.with_name(f".{path.name}.tmp")
        tmp.write_bytes(buf.getvalue())
        tmp.replace(path)
        return path


def load_recording(path: str | Path) -> Recording:
    """Load and validate a recording; `RecordingError` says what is wrong and how to fix it."""
    path = Path(path)
    if not path.is_file():
        raise RecordingError(f"recording {path} does not exist")
    try:
        with np.load(path, allow_pickle=False) as z:
            missing = [k for k in KEYS if k not in z.files]
            if missing:
                raise RecordingError(f"recording {path} lacks key(s) {missing}; it was not written "
                                     "by amot_mj's recorder (format version 1) - record it again")
            arrays = {k: z[k] for k in KEYS}
    except RecordingError:
        raise
    except (zipfile.BadZipFile, EOFError, OSError, ValueError) as err:
        raise RecordingError(f"recording {path} is corrupt or truncated ({type(err).__name__}: "
                             f"{err}); record it again with scripts/record.py") from None
    version = int(arrays["format_version"])
    if version != FORMAT_VERSION:
        raise RecordingError(f"recording {path} has format version {version}; this amot_mj reads "
                             f"version {FORMAT_VERSION}")
    rows = len(arrays["qpos"])
    bad = [k for k in PER_STEP if arrays[k].shape[:1] != (rows,)]
    if bad or rows < 1:
        raise RecordingError(f"recording {path}: per-step arrays {bad} do not all have "
                             f"{rows} rows; the file is inconsistent - record it again")
    n, m = len(arrays["camera_names"]), len(arrays["target_names"])
    if arrays["coverage_matrix"].shape[1:] != (n, m) or arrays["actions"].shape[1:] != (n,):
        raise RecordingError(f"recording {path}: coverage/actions shapes do not match {n} cameras "
                             f"and {m} targets")
    return Recording(
        xml=str(arrays["xml"]), config_json=str(arrays["config_json"]),
        method=str(arrays["method"]), preset=str(arrays["preset"]), seed=int(arrays["seed"]),
        camera_names=[str(s) for s in arrays["camera_names"]],
        target_names=[str(s) for s in arrays["target_names"]],
        qpos=arrays["qpos"], mocap_pos=arrays["mocap_pos"], ctrl=arrays["ctrl"],
        actions=arrays["actions"], assignment=arrays["assignment"].astype(bool),
        has_assignment=bool(arrays["has_assignment"]),
        coverage_matrix=arrays["coverage_matrix"].astype(bool), vdm2c=arrays["vdm2c"],
        m2c=arrays["m2c"], coverage=arrays["coverage"], format_version=version)


class Recorder:
    """Collects a `MultiCameraEnv` rollout: pass ``recorder.on_step`` to
    `amot_mj.evaluate.run_episode`, which calls it after reset (actions None) and every step."""

    def __init__(self, method: str, seed: int):
        self.method, self.seed = method, seed
        self.rows: dict[str, list] = {k: [] for k in PER_STEP}
        self.has_assignment = False
        self.env = None

    def on_step(self, env, policy, actions, infos, met) -> None:
        self.env = env
        n, m = env.sim.n, env.sim.m
        assignment = policy.assignment() if actions is not None else None
        if assignment is not None:
            self.has_assignment = True
        else:
            assignment = np.zeros((n, m), dtype=bool)
        if actions is None:
            arr = np.full(n, -1, dtype=np.int64)
        else:
            arr = np.array([actions[a] for a in env.possible_agents], dtype=np.int64)
        d, g, r = env.data, env.geometry, self.rows
        r["qpos"].append(d.qpos.copy())
        r["mocap_pos"].append(d.mocap_pos.copy())
        r["ctrl"].append(d.ctrl.copy())
        r["actions"].append(arr)
        r["assignment"].append(np.asarray(assignment, dtype=bool).copy())
        r["coverage_matrix"].append(g.covered.copy())
        for k in ("vdm2c", "m2c", "coverage"):
            r[k].append(g.metrics[k])

    def recording(self) -> Recording:
        from amot_mj.sim.arena import camera_name

        env = self.env
        if env is None:
            raise RuntimeError("nothing recorded yet")
        return Recording(
            xml=env.sim.xml, config_json=env.cfg.to_json(), method=self.method,
            preset=env.cfg.name, seed=self.seed,
            camera_names=[camera_name(i) for i in range(env.sim.n)],
            target_names=[f"target{j}" for j in range(env.sim.m)],
            has_assignment=self.has_assignment,
            **{k: np.array(v) for k, v in self.rows.items()})


def record_rollout(cfg, method: str, seed: int, path=None) -> Recording:
    """Run one episode of ``method`` (weights from ``path`` where it needs them) on ``cfg``."""
    from amot_mj.envs import MultiCameraEnv
    from amot_mj.evaluate import run_episode
    from amot_mj.policies import make_policy

    env = MultiCameraEnv(cfg)
    policy = make_policy(method, env, path=path)
    rec = Recorder(method, seed)
    run_episode(env, policy, seed, on_step=rec.on_step)
    return rec.recording()
