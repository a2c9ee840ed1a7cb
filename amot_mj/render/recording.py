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
import math
import zipfile
import zlib
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from amot_mj.errors import FileFormatError
from amot_mj.io import atomic_write_bytes, first_line, parse_json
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
# The recording's MJCF, checked before MuJoCo compiles it (`check_mjcf`): what makes MuJoCo
# allocate beyond the text's own size is bounded.
MJCF_LIMITS = {"elements": 100_000, "bodies": 2_000, "hfield_cells": 2 ** 20,
               "texture_pixels": 2 ** 22, "textures_pixels": 2 ** 23, "mesh_numbers": 2 ** 20,
               "size_memory": 64 * 2 ** 20, "size_int": 10 ** 6, "offscreen": (1920, 1080),
               "shadowsize": 8192, "offsamples": 16}
MJCF_REFUSED = ("include", "replicate", "composite", "flexcomp", "plugin", "extension",
                "instance", "skin", "flex", "model", "attach")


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
    and targets; ``has_assignment`` tells whether the method assigned targets."""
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
        except (ValueError, EOFError, OSError, zipfile.BadZipFile, zlib.error) as err:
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
            except (zipfile.BadZipFile, EOFError, OSError, ValueError, zlib.error) as err:
                raise self.fail(f"member {key!r} is corrupt ({err})") from None
            if got != nbytes or extra:
                raise self.fail(f"member {key!r} does not hold the {nbytes} bytes its header "
                                "implies")
        arr = np.frombuffer(buf, dtype=dtype)
        return arr.reshape(shape, order="F" if fortran else "C")


def _mem_bytes(text: str) -> float:
    """MuJoCo's ``<size memory="...">`` (bytes, with K/M/G/T suffixes) as a number."""
    t = text.strip()
    scale = {"K": 2 ** 10, "M": 2 ** 20, "G": 2 ** 30, "T": 2 ** 40}.get(t[-1:].upper(), 1)
    return float(t[:-1] if scale != 1 else t) * scale


def check_mjcf(xml: str, where: str = "MJCF") -> None:
    """Bound what the XML makes MuJoCo allocate, before it compiles it: no DTD or entity, no
    file, include or generator element (`MJCF_REFUSED`), and the counts and sizes of
    `MJCF_LIMITS` (elements, bodies, heightfield cells, texture pixels, mesh numbers, the
    ``<size>`` arena and the offscreen buffer). ValueError naming the element otherwise."""
    import xml.etree.ElementTree as ET

    L = MJCF_LIMITS
    if "<!DOCTYPE" in xml or "<!ENTITY" in xml:
        raise ValueError(f"{where} has a DTD or an entity; MJCF needs neither")
    try:
        root = ET.fromstring(xml)
    except ET.ParseError as err:
        raise ValueError(f"{where} does not compile (not well-formed XML: {err})") from None

    def num(el, attr, default=0.0):
        try:
            return float(el.get(attr, default))
        except ValueError:
            raise ValueError(f"{where}: <{el.tag} {attr}={el.get(attr)!r}> is not a number") \
                from None

    count = bodies = tex_total = 0
    for el in root.iter():
        count += 1
        if count > L["elements"]:
            raise ValueError(f"{where} has more than {L['elements']} elements")
        tag = el.tag
        if tag in MJCF_REFUSED:
            raise ValueError(f"{where} has a <{tag}> element; a recording's MJCF is compiled "
                             "and self-contained")
        for attr in ("file", "meshdir", "texturedir", "assetdir", "fileright", "fileleft",
                     "fileup", "filedown", "filefront", "fileback"):
            if attr in el.attrib:
                raise ValueError(f"{where}: <{tag} {attr}=...> reads a file; a recording's MJCF "
                                 "is self-contained")
        if tag == "body":
            bodies += 1
            if bodies > L["bodies"]:
                raise ValueError(f"{where} has more than {L['bodies']} bodies")
        elif tag == "hfield":
            cells = num(el, "nrow") * num(el, "ncol")
            if cells > L["hfield_cells"]:
                raise ValueError(f"{where}: hfield {el.get('name')!r} has {cells:.0f} cells, "
                                 f"more than {L['hfield_cells']}")
        elif tag == "texture":
            faces = 6 if el.get("type") in ("cube", "skybox") else 1
            px = num(el, "width") * max(num(el, "height"), 1.0) * faces
            tex_total += px
            if px > L["texture_pixels"] or tex_total > L["textures_pixels"]:
                raise ValueError(f"{where}: texture {el.get('name')!r} of "
                                 f"{el.get('width')} x {el.get('height')} pixels is beyond the "
                                 f"{L['texture_pixels']}-pixel limit (all textures: "
                                 f"{L['textures_pixels']})")
        elif tag == "mesh":
            if "builtin" in el.attrib:
                raise ValueError(f"{where}: mesh {el.get('name')!r} is generated (builtin); a "
                                 "recording's meshes are explicit")
            numbers = sum(len(el.get(a, "").split()) for a in ("vertex", "face", "normal",
                                                               "texcoord"))
            if numbers > L["mesh_numbers"]:
                raise ValueError(f"{where}: mesh {el.get('name')!r} has {numbers} numbers, more "
                                 f"than {L['mesh_numbers']}")
        elif tag == "size":
            for attr, value in el.attrib.items():
                if attr == "memory":
                    try:
                        big = _mem_bytes(value) > L["size_memory"]
                    except ValueError:
                        raise ValueError(f"{where}: <size memory={value!r}> is not a size") \
                            from None
                    if big:
                        raise ValueError(f"{where}: <size memory={value!r}> is more than "
                                         f"{L['size_memory']} bytes")
                elif num(el, attr) > L["size_int"]:
                    raise ValueError(f"{where}: <size {attr}={value!r}> is more than "
                                     f"{L['size_int']}")
        elif tag == "global":
            w, h = L["offscreen"]
            if num(el, "offwidth") > w or num(el, "offheight") > h:
                raise ValueError(f"{where}: offscreen buffer {el.get('offwidth')} x "
                                 f"{el.get('offheight')} is beyond {w} x {h}")
        elif tag == "quality":
            if num(el, "shadowsize") > L["shadowsize"] or num(el, "offsamples") > L["offsamples"]:
                raise ValueError(f"{where}: <quality> shadowsize or offsamples beyond "
                                 f"{L['shadowsize']} / {L['offsamples']}")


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
            _check_sizes(path, z.infolist(), max_bytes)
            names = {n[:-4] for n in z.namelist() if n.endswith(".npy")}
            missing = [k for k in KEYS if k not in names]
            if missing:
                raise RecordingError(f"recording {path} lacks key(s) {missing}; it was not "
                                     "written by amot_mj's recorder (format version 1) - record "
                                     "it again")
            return _load(path, _Reader(path, z, max_bytes))
    except RecordingError:
        raise
    except (zipfile.BadZipFile, zipfile.LargeZipFile, EOFError, OSError, ValueError,
            zlib.error, NotImplementedError) as err:
        raise RecordingError(f"recording {path} is corrupt or truncated ({type(err).__name__}: "
                             f"{err}); record it again with scripts/record.py") from None


def _check_sizes(path: Path, infos, max_bytes: int) -> None:
    """The zip's own directory, before any member is read: each member stored or deflated (what
    numpy writes), the decompressed total within ``max_bytes``, and the compression ratio of
    the whole within `MAX_RATIO` once it is beyond `SMALL_BYTES`."""
    total = packed = 0
    biggest = max(infos, key=lambda i: i.file_size, default=None)
    for info in infos:
        if info.compress_type not in (zipfile.ZIP_STORED, zipfile.ZIP_DEFLATED):
            raise RecordingError(f"recording {path}: member {info.filename!r} uses compression "
                                 f"method {info.compress_type}; numpy writes stored or deflated "
                                 "members - record it again")
        total += info.file_size
        packed += info.compress_size
        if info.file_size > max_bytes or total > max_bytes:
            raise RecordingError(f"recording {path}: its members hold more than the {max_bytes} "
                                 f"bytes allowed decompressed (member {info.filename!r}: "
                                 f"{info.file_size}); record a shorter episode")
    if total > SMALL_BYTES and total > MAX_RATIO * max(packed, 1):
        raise RecordingError(f"recording {path}: {packed} bytes compressed claim {total} bytes "
                             f"decompressed (the largest, member {biggest.filename[:-4]!r}: "
                             f"{biggest.file_size}), a ratio of {total / max(packed, 1):.0f} "
                             f"beyond the {MAX_RATIO} a recording reaches; the file is a zip "
                             "bomb or damaged - record it again")


def _cross_check(r: _Reader, cfg, model, cams, arrays: dict) -> None:
    """The compiled model and the metrics agree with the recording's config."""
    import mujoco

    for name in cams:
        c = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_CAMERA, str(name))
        if abs(float(model.cam_fovy[c]) - cfg.fovy_deg) > 1e-6:
            raise r.fail(f"camera {str(name)!r} of its XML has fovy {float(model.cam_fovy[c])}, "
                         f"its config_json fovy_deg {cfg.fovy_deg}; XML and config disagree")
    if abs(float(model.opt.timestep) - cfg.timestep) > 1e-12:
        raise r.fail(f"its XML has timestep {float(model.opt.timestep)}, its config_json "
                     f"{cfg.timestep}; XML and config disagree")
    if model.nmocap != cfg.n_targets:
        raise r.fail(f"its XML has {model.nmocap} mocap bodies for {cfg.n_targets} targets")
    for k in METRIC_KEYS:
        v = arrays[k]
        if ((v < 0) | (v > 1 + 1e-9)).any():
            t = int(np.flatnonzero((v < 0) | (v > 1 + 1e-9))[0])
            raise r.fail(f"member {k!r} is {v[t]} at step {t}; a share lies in [0, 1]")
    cover = arrays["coverage_matrix"].sum(axis=1)  # (rows, m): cameras per target
    for k, least in (("coverage", 1), ("m2c", 2)):
        if k in arrays and not np.allclose(arrays[k], (cover >= least).mean(axis=1), atol=1e-9):
            t = int(np.flatnonzero(~np.isclose(arrays[k], (cover >= least).mean(axis=1),
                                               atol=1e-9))[0])
            raise r.fail(f"member {k!r} at step {t} ({arrays[k][t]}) disagrees with its "
                         "coverage_matrix")


def _load(path: Path, r: _Reader) -> Recording:
    import mujoco

    from amot_mj.config import from_dict

    scalar = {k: r.read(k, limit=MAX_TEXT_BYTES)[()] for k in SCALARS}
    version = int(scalar["format_version"])
    if version != FORMAT_VERSION:
        raise RecordingError(f"recording {path} has format version {version}; this amot_mj reads "
                             f"version {FORMAT_VERSION}")
    try:
        cfg_dict = parse_json(str(scalar["config_json"]), "config_json")
        cfg = from_dict(cfg_dict)
    except (ValueError, TypeError) as err:
        raise r.fail(f"its config_json is not a valid amot_mj config ({err})") from None
    n, m = cfg.n_cameras, cfg.n_targets
    cams = r.read("camera_names", lambda s: s == (n,), limit=MAX_TEXT_BYTES)
    targets = r.read("target_names", lambda s: s == (m,), limit=MAX_TEXT_BYTES)
    try:
        check_mjcf(str(scalar["xml"]), "its XML")
    except ValueError as err:
        raise r.fail(str(err)) from None
    try:
        model = mujoco.MjModel.from_xml_string(str(scalar["xml"]))
    except Exception as err:  # mujoco raises ValueError, but be safe about its types
        raise r.fail(f"its XML does not compile ({first_line(err)[:200]})") from None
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
    _cross_check(r, cfg, model, cams, arrays)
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
        """Record the state after a reset (``actions`` None) or a step: joints, targets, setpoints,
        the agents' ``actions`` ({agent: action}), ``policy``'s assignment (if it has one), coverage
        and metrics of ``env``. ``infos`` and ``met`` are not read."""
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
        """The `Recording` of what was collected so far; RuntimeError before the first call of
        `on_step`."""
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
