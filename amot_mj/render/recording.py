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
import json
import math
import zipfile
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

# What every member must be: dtype kinds and number of dimensions ("U": str, "i": int,
# "f": float, "b": bool). Shapes are then checked against the config and the compiled XML.
SPEC = {"format_version": ("i", 0), "xml": ("U", 0), "config_json": ("U", 0), "method": ("U", 0),
        "preset": ("U", 0), "seed": ("i", 0), "has_assignment": ("b", 0),
        "camera_names": ("U", 1), "target_names": ("U", 1),
        "qpos": ("f", 2), "mocap_pos": ("f", 3), "ctrl": ("f", 2), "actions": ("i", 2),
        "assignment": ("b", 3), "coverage_matrix": ("b", 3),
        **{k: ("f", 1) for k in METRIC_KEYS}}
MAX_TEXT_BYTES = 64 * 2 ** 20  # the XML and config members (str, 4 bytes per character)
MAX_BYTES = 4 * 2 ** 30  # all members together, decompressed
MAX_MEMBERS = 64


class RecordingError(FileFormatError):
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
        """Write the recording atomically (no stray temporary file, even on failure)."""
        arrays = {k: np.asarray(getattr(self, k)) for k in KEYS}
        buf = io.BytesIO()
        np.savez_compressed(buf, **arrays)
        try:
            return atomic_write_bytes(path, buf.getvalue())
        except FileFormatError as err:
            raise RecordingError(str(err)) from None


class _Reader:
    """Reads members of an .npz one at a time: header first (dtype, shape), checked against what
    the format allows, then exactly the bytes the header implies, never more."""

    def __init__(self, path: Path, z: zipfile.ZipFile, budget: int):
        self.path, self.z, self.budget = path, z, budget

    def fail(self, what: str) -> RecordingError:
        return RecordingError(f"recording {self.path}: {what}; it was not written by amot_mj's "
                              "recorder (format version 1) or is damaged - record it again")

    def header(self, key: str):
        kind, ndim = SPEC[key]
        try:
            info = self.z.getinfo(f"{key}.npy")
        except KeyError:
            raise self.fail(f"lacks key {key!r}") from None
        f = self.z.open(info)
        try:
            version = np.lib.format.read_magic(f)
            if version == (1, 0):
                shape, fortran, dtype = np.lib.format.read_array_header_1_0(f)
            elif version == (2, 0):
                shape, fortran, dtype = np.lib.format.read_array_header_2_0(f)
            else:
                raise self.fail(f"member {key!r} has .npy version {version}")
        except (ValueError, EOFError, OSError, zipfile.BadZipFile) as err:
            f.close()
            raise self.fail(f"member {key!r} has no valid .npy header ({err})") from None
        if dtype.hasobject or dtype.kind != kind or len(shape) != ndim:
            f.close()
            raise self.fail(f"member {key!r} is {dtype} with shape {shape}; the format needs "
                            f"{ndim} dimension(s) of kind {kind!r}")
        return info, f, shape, fortran, dtype

    def read(self, key: str, shape_ok=None, limit: int | None = None) -> np.ndarray:
        info, f, shape, fortran, dtype = self.header(key)
        with f:
            if shape_ok is not None and not shape_ok(shape):
                raise self.fail(f"member {key!r} has shape {shape}, which does not fit the rest "
                                "of the recording")
            nbytes = math.prod(shape) * dtype.itemsize
            if limit is not None and nbytes > limit:
                raise self.fail(f"member {key!r} claims {nbytes} bytes, more than the "
                                f"{limit} allowed")
            if nbytes > self.budget:
                raise self.fail(f"member {key!r} claims {nbytes} bytes, beyond what is left of "
                                f"the {MAX_BYTES}-byte limit on a recording")
            if info.file_size != f.tell() + nbytes:
                raise self.fail(f"member {key!r} holds {info.file_size} bytes where its header "
                                f"implies {f.tell() + nbytes}")
            self.budget -= nbytes
            buf = bytearray(nbytes)
            view, got = memoryview(buf), 0
            try:
                while got < nbytes:
                    k = f.readinto(view[got:])
                    if not k:
                        break
                    got += k
                extra = f.read(1)  # reaching the end checks the CRC
            except (zipfile.BadZipFile, EOFError, OSError, ValueError) as err:
                raise self.fail(f"member {key!r} is corrupt ({err})") from None
            if got != nbytes or extra:
                raise self.fail(f"member {key!r} does not hold the {nbytes} bytes its header "
                                "implies")
        arr = np.frombuffer(buf, dtype=dtype)
        return arr.reshape(shape, order="F" if fortran else "C")


def load_recording(path: str | Path, max_bytes: int = MAX_BYTES) -> Recording:
    """Load and validate a recording; `RecordingError` says what is wrong and how to fix it.

    Nothing is unpickled (no member may hold objects) and nothing is read before its header is
    checked: dtype and number of dimensions against the format, shapes against the recording's
    own config and compiled XML, and byte counts against what the header implies, so a file
    cannot make the loader allocate more than the recording it claims to be.
    """
    path = Path(path)
    if not path.is_file():
        raise RecordingError(f"recording {path} does not exist")
    try:
        with zipfile.ZipFile(path) as z:
            if len(z.infolist()) > MAX_MEMBERS:
                raise RecordingError(f"recording {path} has {len(z.infolist())} members; the "
                                     "format has 18 - record it again")
            names = {n[:-4] for n in z.namelist() if n.endswith(".npy")}
            missing = [k for k in KEYS if k not in names]
            if missing:
                raise RecordingError(f"recording {path} lacks key(s) {missing}; it was not "
                                     "written by amot_mj's recorder (format version 1) - record "
                                     "it again")
            return _load(path, _Reader(path, z, max_bytes))
    except RecordingError:
        raise
    except (zipfile.BadZipFile, zipfile.LargeZipFile, EOFError, OSError, ValueError) as err:
        raise RecordingError(f"recording {path} is corrupt or truncated ({type(err).__name__}: "
                             f"{err}); record it again with scripts/record.py") from None


def _load(path: Path, r: _Reader) -> Recording:
    import mujoco

    from amot_mj.config import from_dict

    scalar = {k: r.read(k, limit=MAX_TEXT_BYTES)[()] for k in SCALARS}
    version = int(scalar["format_version"])
    if version != FORMAT_VERSION:
        raise RecordingError(f"recording {path} has format version {version}; this amot_mj reads "
                             f"version {FORMAT_VERSION}")
    try:
        cfg_dict = json.loads(str(scalar["config_json"]))
        cfg = from_dict(cfg_dict)
    except (json.JSONDecodeError, ValueError, TypeError) as err:
        raise r.fail(f"its config_json is not a valid amot_mj config ({err})") from None
    n, m = cfg.n_cameras, cfg.n_targets
    cams = r.read("camera_names", lambda s: s == (n,), limit=MAX_TEXT_BYTES)
    targets = r.read("target_names", lambda s: s == (m,), limit=MAX_TEXT_BYTES)
    try:
        model = mujoco.MjModel.from_xml_string(str(scalar["xml"]))
    except Exception as err:  # mujoco raises ValueError, but be safe about its types
        raise r.fail(f"its XML does not compile ({str(err).splitlines()[0][:200]})") from None
    for name in cams:
        if mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_CAMERA, str(name)) < 0:
            raise r.fail(f"camera {str(name)!r} is not in its own XML")
    for name in targets:
        b = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_BODY, str(name))
        if b < 0 or model.body_mocapid[b] < 0:
            raise r.fail(f"target {str(name)!r} is not a mocap body of its own XML")
    max_rows = cfg.episode_steps + 1
    arrays = {"qpos": r.read("qpos", lambda s: 1 <= s[0] <= max_rows and s[1] == model.nq)}
    rows = arrays["qpos"].shape[0]
    want = {"mocap_pos": (rows, model.nmocap, 3), "ctrl": (rows, model.nu),
            "actions": (rows, n), "assignment": (rows, n, m), "coverage_matrix": (rows, n, m),
            **{k: (rows,) for k in METRIC_KEYS}}
    for k, shape in want.items():
        arrays[k] = r.read(k, lambda s, shape=shape: s == shape)
    for k in ("qpos", "mocap_pos", "ctrl") + METRIC_KEYS:
        if not np.isfinite(arrays[k]).all():
            raise r.fail(f"member {k!r} holds NaN or infinite values")
    a = arrays["actions"]
    if (a[0] != -1).any() or (a[1:] < 0).any() or (a[1:] > 8).any():
        raise r.fail("its actions are not -1 in row 0 and 0..8 after")
    return Recording(
        xml=str(scalar["xml"]), config_json=str(scalar["config_json"]),
        method=str(scalar["method"]), preset=str(scalar["preset"]), seed=int(scalar["seed"]),
        camera_names=[str(s) for s in cams], target_names=[str(s) for s in targets],
        has_assignment=bool(scalar["has_assignment"]), format_version=version, **arrays)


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
        for k in METRIC_KEYS:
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
