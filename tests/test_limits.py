"""The limits of README's "Errors and limits" that no other test reaches, each at the smallest
input beyond it: zips whose directories claim sizes they never hold, sparse files, a few
elements past a count. Each refusal is an `amot_mj.errors.AmotError` naming the limit; where the
README says the check comes before anything is allocated, the refusal's peak allocation
(tracemalloc) stays small or it comes before MuJoCo compiles or torch is imported."""

from __future__ import annotations

import io
import json
import os
import struct
import subprocess
import sys
import tracemalloc
import zipfile
from pathlib import Path

import numpy as np
import pytest

from amot_mj.errors import AmotError

ROOT = Path(__file__).resolve().parents[1]
SMALL = 4 * 2 ** 20  # the most a refusal may allocate (bytes, tracemalloc's peak)


def refused(call, *names: str) -> str:
    """The AmotError ``call()`` raises, whose message must name every one of ``names``; the
    call's peak allocation stays under `SMALL` (measured on a second call, after the first has
    imported what it needs)."""
    with pytest.raises(AmotError):
        call()
    tracemalloc.start()
    try:
        with pytest.raises(AmotError) as err:
            call()
        peak = tracemalloc.get_traced_memory()[1]
    finally:
        tracemalloc.stop()
    msg = str(err.value)
    for name in names:
        assert name in msg, (name, msg)
    assert peak < SMALL, (peak, msg)
    return msg


def claim_sizes(path: Path, sizes: dict[str, int]) -> Path:
    """Rewrite the central directory of the zip ``path`` so that member ``name`` claims
    ``sizes[name]`` bytes decompressed (under 4 GiB, no zip64), holding what it held."""
    raw = bytearray(path.read_bytes())
    at = raw.find(b"PK\x01\x02")
    while at >= 0:
        n_name, = struct.unpack_from("<H", raw, at + 28)
        name = raw[at + 46:at + 46 + n_name].decode()
        if name in sizes:
            struct.pack_into("<I", raw, at + 24, sizes[name])
        at = raw.find(b"PK\x01\x02", at + 46)
    path.write_bytes(bytes(raw))
    return path


# ---- SB3 checkpoints: 1 GiB decompressed ----
def test_an_sb3_zip_claiming_more_than_1_gib_is_refused_unread(tmp_path):
    from amot_mj.policies.sb3_checkpoints import MAX_CHECKPOINT_BYTES, _sb3_data_keys

    assert MAX_CHECKPOINT_BYTES == 2 ** 30
    path = tmp_path / "latest.zip"
    with zipfile.ZipFile(path, "w") as z:
        z.writestr("data", json.dumps({"num_timesteps": 10, "n_envs": 2}))
        z.writestr("policy.pth", b"x" * 64)
    _sb3_data_keys(path)  # as written: accepted
    claim_sizes(path, {"policy.pth": MAX_CHECKPOINT_BYTES + 1})
    refused(lambda: _sb3_data_keys(path), str(MAX_CHECKPOINT_BYTES), "decompressed")


# ---- YAML files: 1 MiB ----
def sparse(path: Path, size: int) -> Path:
    """A file of ``size`` bytes that takes no disk (and that nobody should read)."""
    with open(path, "wb") as f:
        f.truncate(size)
    return path


def test_a_config_file_beyond_1_mib_is_refused_unread(tmp_path):
    from amot_mj.config import load_config
    from amot_mj.config_files import MAX_YAML_BYTES

    assert MAX_YAML_BYTES == 2 ** 20
    path = sparse(tmp_path / "big.yaml", MAX_YAML_BYTES + 1)
    refused(lambda: load_config(path), str(MAX_YAML_BYTES), str(MAX_YAML_BYTES + 1))


def test_a_sweep_file_beyond_1_mib_is_refused_unread(tmp_path):
    from amot_mj.config_files import MAX_YAML_BYTES
    from amot_mj.sweep import load_sweep

    path = sparse(tmp_path / "big.yaml", MAX_YAML_BYTES + 1)
    refused(lambda: load_sweep(path), "sweep file", str(MAX_YAML_BYTES))


# ---- recordings: 2 GiB in all, 4 MiB an XML or config member ----
def npy(a) -> bytes:
    buf = io.BytesIO()
    np.save(buf, a, allow_pickle=False)
    return buf.getvalue()


def npy_header(dtype: str, shape: tuple) -> bytes:
    """A .npy header alone, claiming an array of ``dtype`` and ``shape`` it does not hold."""
    buf = io.BytesIO()
    np.lib.format.write_array_header_1_0(buf, {"descr": dtype, "fortran_order": False,
                                               "shape": shape})
    return buf.getvalue()


def recording_zip(path: Path, members: dict[str, bytes]) -> Path:
    """An .npz with every member a recording has (`KEYS`): ``members``' bytes, one byte for the
    others (never read: the refusal comes first)."""
    from amot_mj.render.recording import KEYS

    with zipfile.ZipFile(path, "w", zipfile.ZIP_DEFLATED) as z:
        for k in KEYS:
            z.writestr(f"{k}.npy", members.get(k, b"\0"))
    return path


def test_a_recording_claiming_more_than_2_gib_in_all_is_refused_unread(tmp_path):
    from amot_mj.render.recording import MAX_BYTES, load_recording

    assert MAX_BYTES == 2 * 2 ** 30
    path = recording_zip(tmp_path / "big.npz", {})
    third = MAX_BYTES // 3 + 1  # no member beyond the limit alone: the sum is
    claim_sizes(path, {"qpos.npy": third, "mocap_pos.npy": third, "ctrl.npy": third})
    refused(lambda: load_recording(path), str(MAX_BYTES), "decompressed")


@pytest.mark.parametrize("key", ["xml", "config_json"])
def test_an_xml_or_config_member_beyond_4_mib_is_refused_unread(tmp_path, key):
    from amot_mj.render.recording import MAX_TEXT_BYTES, load_recording

    assert MAX_TEXT_BYTES == 4 * 2 ** 20
    chars = MAX_TEXT_BYTES // 4 + 1  # 4 bytes a character
    members = {"format_version": npy(np.array(1)), "xml": npy(np.array("<mujoco/>")),
               key: npy_header(f"<U{chars}", ())}
    path = recording_zip(tmp_path / "big.npz", members)
    msg = refused(lambda: load_recording(path), str(MAX_TEXT_BYTES), repr(key))
    assert "claims" in msg


# ---- a recording's MJCF, before MuJoCo compiles it ----
def mjcf(body: str = "", asset: str = "", visual: str = "", extra: str = "") -> str:
    return (f"<mujoco><visual>{visual}</visual><asset>{asset}</asset>"
            f"<worldbody>{body}</worldbody>{extra}</mujoco>")


def texture(name: str, width: int, height: int, kind: str = "2d") -> str:
    return (f'<texture name="{name}" type="{kind}" builtin="flat" rgb1="1 1 1" '
            f'width="{width}" height="{height}"/>')


def mesh(numbers: int) -> str:
    return f'<mesh name="m" vertex="{" ".join(["0"] * numbers)}"/>'


@pytest.mark.parametrize("ok, over, limit", [
    (mjcf(body="<body/>" * 2000), mjcf(body="<body/>" * 2001), "2000 bodies"),
    (mjcf(body="<site/>" * (100_000 - 4)), mjcf(body="<site/>" * (100_000 - 3)),
     "100000 elements"),  # 4 elements besides the sites
    (mjcf(asset=mesh(2 ** 20)), mjcf(asset=mesh(2 ** 20 + 1)), str(2 ** 20)),
    (mjcf(asset=texture("t", 2048, 2048)), mjcf(asset=texture("t", 2048, 2049)),
     str(2 ** 22)),
    (mjcf(asset=texture("t", 836, 836, "cube")), mjcf(asset=texture("t", 837, 837, "cube")),
     str(2 ** 22)),
    (mjcf(asset=texture("a", 2048, 2048) + texture("b", 2048, 2048)),
     mjcf(asset=texture("a", 2048, 2048) + texture("b", 2048, 2048) + texture("c", 1, 1)),
     str(2 ** 23)),
    (mjcf(visual='<global offwidth="1920" offheight="1080"/>'),
     mjcf(visual='<global offwidth="1921" offheight="1080"/>'), "1920 x 1080"),
    (mjcf(visual='<global offwidth="1920" offheight="1080"/>'),
     mjcf(visual='<global offwidth="1920" offheight="1081"/>'), "1920 x 1080"),
    (mjcf(), mjcf(extra='<extension><plugin plugin="mujoco.elasticity.solid"/></extension>'),
     "<extension>"),
    (mjcf(), mjcf(body='<body><plugin instance="p"/></body>'), "<plugin>"),
])
def test_an_mjcf_one_past_a_limit_is_refused_before_mujoco_compiles(ok, over, limit):
    """The XML at the limit passes the check; one element, pixel or number more is refused
    with an AmotError naming the limit, by `check_mjcf`, which `load_recording` runs before
    MuJoCo compiles anything (it imports no MuJoCo)."""
    from amot_mj.render.recording import check_mjcf

    check_mjcf(ok, "its XML")
    with pytest.raises(AmotError) as err:
        check_mjcf(over, "its XML")
    assert limit in str(err.value), str(err.value)
    assert isinstance(err.value, ValueError)  # as load_recording catches it


@pytest.mark.parametrize("xml, limit", [
    (mjcf(body="<body/>" * 2001), "2000 bodies"),
    (mjcf(asset=texture("t", 837, 837, "cube")), str(2 ** 22)),
    (mjcf(visual='<global offwidth="3840" offheight="2160"/>'), "1920 x 1080"),
    (mjcf(extra='<extension><plugin plugin="mujoco.elasticity.solid"/></extension>'),
     "<extension>"),
])
def test_load_recording_refuses_such_an_mjcf_before_mujoco_compiles(tmp_path, monkeypatch, xml,
                                                                    limit):
    import mujoco

    from amot_mj.config import load_config
    from amot_mj.render.recording import RecordingError, load_recording

    def compiled(*a, **k):
        raise AssertionError("MuJoCo compiled the XML")

    monkeypatch.setattr(mujoco.MjModel, "from_xml_string", compiled)
    cfg = load_config("n4m5")
    members = {"format_version": np.array(1), "xml": np.array(xml),
               "config_json": np.array(cfg.to_json()), "method": np.array("greedy"),
               "preset": np.array("n4m5"), "seed": np.array(1),
               "has_assignment": np.array(False),
               "camera_names": np.array([f"cam{i}" for i in range(cfg.n_cameras)]),
               "target_names": np.array([f"target{j}" for j in range(cfg.n_targets)])}
    path = recording_zip(tmp_path / "x.npz", {k: npy(v) for k, v in members.items()})
    with pytest.raises(RecordingError, match="its XML") as err:
        load_recording(path)
    assert limit in str(err.value), str(err.value)


# ---- the train-* commands: --n-envs 1..1024, widths 1..4096 ----
TRAIN_REFUSALS = [
    (["train-executor", "--n-envs", "1025"], "--n-envs 1025", "1..1024"),
    (["train-executor", "--net-arch", "64", "4097"], "--net-arch 4097", "1..4096"),
    (["train-coordinator", "--n-envs", "1025"], "--n-envs 1025", "1..1024"),
    (["train-coordinator", "--net-arch", "4097"], "--net-arch 4097", "1..4096"),
    (["train-coordinator", "--hidden", "4097"], "--hidden 4097", "1..4096"),
    (["train-marl", "--n-envs", "1025"], "--n-envs 1025", "1..1024"),
    (["train-marl", "--hidden", "4097"], "--hidden 4097", "1..4096"),
]


def test_the_training_commands_refuse_n_envs_and_widths_beyond_their_limits(tmp_path):
    """Each command ends with one ``error:`` line naming the flag and its range, exit status 2,
    before torch is imported. The trainers are replaced by a stub that fails the test, so a
    missing check can never start a training."""
    code = (
        "import contextlib, io, json, sys, types\n"
        "stub = types.ModuleType('amot_mj.trainers')\n"
        "def trained(*a, **k):\n    raise SystemExit('a training started')\n"
        "stub.__getattr__ = lambda name: trained\n"
        "sys.modules['amot_mj.trainers'] = stub\n"
        "from amot_mj.commands import main\n"
        "out = []\n"
        "for argv in json.loads(sys.argv[1]):\n"
        "    err = io.StringIO()\n"
        "    with contextlib.redirect_stderr(err):\n"
        "        rc = main(argv + ['--runs-dir', sys.argv[2], '--total-steps', '1'])\n"
        "    out.append([rc, err.getvalue()])\n"
        "print(json.dumps([out, 'torch' in sys.modules]))\n")
    res = subprocess.run([sys.executable, "-c", code, json.dumps([a for a, _, _ in TRAIN_REFUSALS]),
                          str(tmp_path / "runs")], capture_output=True, text=True, timeout=300,
                         cwd=tmp_path, env={**os.environ, "PYTHONPATH": str(ROOT),
                                            "MUJOCO_GL": "egl"})
    assert res.returncode == 0, res.stdout[-1500:] + res.stderr[-1500:]
    out, torch = json.loads(res.stdout.strip().splitlines()[-1])
    for (argv, flag, allowed), (rc, err) in zip(TRAIN_REFUSALS, out, strict=True):
        lines = err.strip().splitlines()
        assert rc == 2 and len(lines) == 1 and lines[0].startswith("error: "), (argv, rc, err)
        assert flag in lines[0] and allowed in lines[0], (argv, lines[0])
    assert not torch
    assert not (tmp_path / "runs").exists()


def test_a_set_value_over_a_mib_is_refused_before_it_is_parsed():
    """--set values (and every YAML text) hold at most 1 MiB, as the README's limits say."""
    from amot_mj.cli import parse_set_pairs
    from amot_mj.errors import UsageError

    with pytest.raises(UsageError, match="1048576 bytes"):
        parse_set_pairs(["beta=" + "1" * ((1 << 20) + 1)])
