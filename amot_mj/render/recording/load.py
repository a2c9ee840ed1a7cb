"""Reading a recording (`load_recording`): the zip's directory first, then each member's header
checked against the format and the recording's own config and XML before its bytes are read."""

from __future__ import annotations

import math
import tokenize
import zipfile
import zlib
from pathlib import Path

import numpy as np

from amot_mj.io import first_line, parse_json
from amot_mj.render.recording.mjcf import check_mjcf
from amot_mj.render.recording.schema import (
    FORMAT_VERSION,
    KEYS,
    MAX_BYTES,
    MAX_MEMBERS,
    MAX_RATIO,
    MAX_TEXT_BYTES,
    METRIC_KEYS,
    SCALARS,
    SMALL_BYTES,
    SPEC,
    Recording,
    RecordingError,
)
from amot_mj.text import noun_for, plural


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
        except (ValueError, SyntaxError, TypeError, tokenize.TokenError, EOFError, OSError,
                zipfile.BadZipFile, zlib.error) as err:  # numpy tokenizes and evaluates the
            # header's dict as a Python literal
            f.close()
            raise self.fail(f"member {key!r} has no valid .npy header ({err})") from None
        if dtype.hasobject or dtype.kind != kind or len(shape) != ndim:
            f.close()
            raise self.fail(f"member {key!r} is {dtype} with shape {shape}; the format needs "
                            f"{plural(ndim, 'dimension')} of kind {kind!r}")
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


def load_recording(path: str | Path, max_bytes: int = MAX_BYTES) -> Recording:
    """Load and validate a recording; `RecordingError` says what is wrong and how to fix it.

    Nothing is unpickled (no member may hold objects) and nothing is read before its header is
    checked: dtype and number of dimensions against the format, shapes against the recording's
    own config and compiled XML, and byte counts against what the header implies, so a file
    cannot make the loader allocate more than the recording it claims to be.

    Args:
        path: The recording, a ``.npz`` file written by the recorder (`amot-mj record`).
        max_bytes: The most bytes all members together may hold, decompressed.

    Returns:
        The `Recording`: its config, compiled XML and every step's state and metrics.

    Raises:
        RecordingError: The file is missing, corrupt, truncated, too large, or not of the
            recorder's format.
        UsageError: ``path`` is neither a str nor os.PathLike.
    """
    import os

    if isinstance(path, bool) or not isinstance(path, (str, os.PathLike)):
        from amot_mj.errors import UsageError

        raise UsageError(f"load_recording: path must be a str or os.PathLike (a .npz file), got "
                         f"{type(path).__name__}")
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
                raise RecordingError(f"recording {path} lacks {noun_for(len(missing), 'key')} "
                                     f"{missing}; it was not "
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
        if info.flag_bits & 0x1:  # zipfile would ask for a password (RuntimeError)
            raise RecordingError(f"recording {path}: member {info.filename!r} is encrypted; a "
                                 "recording is never encrypted - record it again")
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
        raise r.fail(f"its XML has {plural(model.nmocap, 'mocap body')} for "
                     f"{plural(cfg.n_targets, 'target')}")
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
    members = set(r.z.namelist())
    for k, shape in (("cams_present", (rows, n)), ("targets_present", (rows, m))):
        if f"{k}.npy" in members:  # optional: recordings of worlds where who is there changes
            arrays[k] = r.read(k, lambda s, shape=shape: s == shape)
    for k in ("qpos", "mocap_pos", "ctrl") + METRIC_KEYS:
        if not np.isfinite(arrays[k]).all():
            raise r.fail(f"member {k!r} holds NaN or infinite values")
    a = arrays["actions"]
    low = -1 if cfg.layout is not None or cfg.events else 0  # -1: a camera absent or failed
    if (a[0] != -1).any() or (a[1:] < low).any() or (a[1:] > 8).any():
        raise r.fail("its actions are not -1 in row 0 and 0..8 after" + (
            " (or -1 for a camera absent or failed)" if low < 0 else ""))
    _cross_check(r, cfg, model, cams, arrays)
    return Recording(
        xml=str(scalar["xml"]), config_json=str(scalar["config_json"]),
        method=str(scalar["method"]), preset=str(scalar["preset"]), seed=int(scalar["seed"]),
        camera_names=[str(s) for s in cams], target_names=[str(s) for s in targets],
        has_assignment=bool(scalar["has_assignment"]), format_version=version, **arrays)
