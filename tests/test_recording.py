"""Recordings, dm_control replay, and headless MP4."""

import subprocess
import sys
from pathlib import Path

import imageio.v2 as imageio
import mujoco
import numpy as np
import pytest

from amot_mj.config import load_config
from amot_mj.render.recording import KEYS, RecordingError, load_recording, record_rollout
from amot_mj.render.replay import Replay
from amot_mj.render.video import render_recording

ROOT = Path(__file__).resolve().parents[1]


@pytest.fixture(scope="module")
def rec_file(tmp_path_factory):
    rec = record_rollout(load_config("n4m5", episode_steps=40), "greedy", 7)
    return rec.save(tmp_path_factory.mktemp("rec") / "greedy.npz")


@pytest.mark.parametrize("preset", ["n4m5", "n6m6"])
def test_record_replay_check_is_exact(preset, tmp_path):
    rec = record_rollout(load_config(preset, episode_steps=80), "greedy", 11)
    path = rec.save(tmp_path / "r.npz")
    replay = Replay.from_file(path)
    assert replay.steps == 80
    assert replay.check() == []
    # the replayed metrics are the recorded ones, step by step
    t = 37
    obs = replay.recompute(t)
    assert obs.metrics["vdm2c"] == replay.rec.vdm2c[t]


def test_recording_is_self_contained_and_named(rec_file):
    rec = load_recording(rec_file)
    model = mujoco.MjModel.from_xml_string(rec.xml)  # no other file needed
    assert model.nq == rec.qpos.shape[1] and model.nmocap == 5
    assert rec.qpos.shape == (41, 8) and rec.mocap_pos.shape == (41, 5, 3)
    assert rec.actions.shape == (41, 4) and (rec.actions[0] == -1).all()
    assert rec.coverage_matrix.shape == (41, 4, 5) and not rec.has_assignment
    replay = Replay(rec)
    physics = replay.seek(20)
    assert physics.named.data.cam_xpos["rig0/cam0"] == pytest.approx([50.0, 0.0, 50.0])
    assert np.allclose(physics.named.data.qpos["rig0/pan"], rec.qpos[20][0])
    pos = replay.target_positions(20)
    assert np.allclose(pos["target2"], rec.mocap_pos[20][2])
    angles = replay.joint_angles(20)
    assert set(angles) == {"rig0/cam0", "rig1/cam1", "rig2/cam2", "rig3/cam3"}


def test_tampered_recording_reports_mismatch(rec_file, tmp_path):
    rec = load_recording(rec_file)
    rec.vdm2c = rec.vdm2c.copy()
    rec.vdm2c[5] += 0.25
    rec.coverage_matrix = rec.coverage_matrix.copy()
    rec.coverage_matrix[9, 0, 0] = ~rec.coverage_matrix[9, 0, 0]
    bad = Replay(rec).check()
    assert {(m.step, m.what) for m in bad} >= {(5, "vdm2c"), (9, "coverage_matrix")}


def test_corrupt_truncated_and_missing_keys(rec_file, tmp_path):
    garbage = tmp_path / "garbage.npz"
    garbage.write_bytes(b"\x00" * 100)
    with pytest.raises(RecordingError, match="corrupt or truncated"):
        load_recording(garbage)
    truncated = tmp_path / "truncated.npz"
    data = rec_file.read_bytes()
    truncated.write_bytes(data[: len(data) // 2])
    with pytest.raises(RecordingError, match="corrupt or truncated"):
        load_recording(truncated)
    with np.load(rec_file) as z:
        arrays = {k: z[k] for k in KEYS if k != "mocap_pos"}
    missing = tmp_path / "missing.npz"
    np.savez(missing, **arrays)
    with pytest.raises(RecordingError, match=r"lacks keys? \['mocap_pos'\]"):
        load_recording(missing)
    pickled = tmp_path / "pickled.npz"
    np.savez(pickled, **{**arrays, "mocap_pos": np.array([{"a": 1}], dtype=object)})
    with pytest.raises(RecordingError, match="corrupt"):  # refused: allow_pickle=False
        load_recording(pickled)
    with pytest.raises(RecordingError, match="does not exist"):
        load_recording(tmp_path / "nope.npz")


def test_replay_bad_step_and_camera(rec_file):
    replay = Replay.from_file(rec_file)
    with pytest.raises(IndexError, match="0..40"):
        replay.seek(41)
    with pytest.raises(KeyError, match="unknown camera"):
        replay.check_camera("rig9/cam9")


def replay_cli(*args):
    return subprocess.run([sys.executable, str(ROOT / "scripts" / "replay.py"), *map(str, args)],
                          capture_output=True, text=True, cwd=ROOT, timeout=300)


def test_replay_cli(rec_file, tmp_path):
    out = replay_cli(rec_file, "--check")
    assert out.returncode == 0 and "0 mismatches" in out.stdout
    out = replay_cli(rec_file, "--every", 10)
    assert out.returncode == 0 and "VDM2C" in out.stdout and len(out.stdout.splitlines()) == 7
    png = tmp_path / "v.png"
    out = replay_cli(rec_file, "--step", 10, "--camera", "rig2/cam2", "--out", png)
    assert out.returncode == 0, out.stderr
    img = imageio.imread(png)
    assert img.shape == (336, 640, 3) and img.std() > 5
    out = replay_cli(rec_file, "--step", 400, "--camera", "rig2/cam2", "--out", png)
    assert out.returncode == 2 and "out of range" in out.stderr
    out = replay_cli(rec_file, "--step", 4, "--camera", "cam77", "--out", png)
    assert out.returncode == 2 and "unknown camera" in out.stderr
    bad = tmp_path / "bad.npz"
    bad.write_bytes(b"PK\x03\x04junk")
    out = replay_cli(bad)
    assert out.returncode == 2 and "corrupt or truncated" in out.stderr


def test_mp4_frame_count_and_size(tmp_path):
    rec = record_rollout(load_config("n6m5", episode_steps=12), "oracle", 3)
    stats = render_recording(rec, tmp_path / "o.mp4", progress=False)
    reader = imageio.get_reader(tmp_path / "o.mp4")
    frames = [f for f in reader]
    assert len(frames) == 13 == stats["frames"]
    assert frames[0].shape == (336, 1600, 3)
    assert stats["size"] == (1600, 336)


def test_no_gl_gives_clear_error(tmp_path):
    code = ("import amot_mj\nfrom amot_mj.drawing.offscreen import make_renderer\n"
            "from amot_mj.sim import Simulation\n"
            "make_renderer(Simulation(amot_mj.load_config('n4m5')).model, 64, 64)\n")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                         env={"MUJOCO_GL": "osmesa", "PATH": "/usr/bin:/bin",
                              "LD_LIBRARY_PATH": str(tmp_path)}, timeout=120)
    assert out.returncode != 0
    assert "MUJOCO_GL" in out.stderr and ("osmesa" in out.stderr.lower() or "egl" in out.stderr.lower())


def test_env_render_rgb_array():
    from amot_mj.envs import ExecutorEnv, MultiCameraEnv

    env = MultiCameraEnv(load_config("n6m5"), render_mode="rgb_array")
    env.reset(seed=0)
    frame = env.render()
    assert frame.shape == (336, 1600, 3) and frame.dtype == np.uint8 and frame.std() > 5
    env.close()
    ex = ExecutorEnv(load_config("n4m5"), k=1, render_mode="rgb_array")
    ex.reset(seed=0)
    assert ex.render().shape == (336, 960, 3)
    ex.close()
    assert MultiCameraEnv(load_config("n4m5")).render() is None


def test_an_encrypted_member_or_a_wrong_path_type_is_named(rec_file, tmp_path):
    """zipfile would raise RuntimeError (a password) for an encrypted member: the loader names
    it first, from the zip's directory; a path of the wrong type is a UsageError."""
    import zipfile

    from amot_mj.errors import UsageError

    raw = bytearray(Path(rec_file).read_bytes())
    for sig, at in ((b"PK\x01\x02", 8), (b"PK\x03\x04", 6)):  # central and local headers
        i = raw.find(sig)
        while i >= 0:
            raw[i + at] |= 0x1  # the "encrypted" bit, as an encrypting writer sets it
            i = raw.find(sig, i + 4)
    bad = tmp_path / "encrypted.npz"
    bad.write_bytes(bytes(raw))
    with zipfile.ZipFile(bad) as z:
        assert all(info.flag_bits & 0x1 for info in z.infolist())
        with pytest.raises(RuntimeError):  # what zipfile itself raises
            z.read(z.namelist()[0])
    with pytest.raises(RecordingError, match="is encrypted"):
        load_recording(bad)
    for wrong in (123, b"x.npz", None):
        with pytest.raises(UsageError, match="path must be a str or os.PathLike"):
            load_recording(wrong)


def test_a_camera_that_fails_is_recorded_with_no_action_and_replays_exactly(tmp_path):
    cfg = load_config("n6m6", episode_steps=40, camera_failures=1)
    rec = record_rollout(cfg, "scripted", 5)
    failed = (rec.actions[1:] == -1).any(axis=0)
    assert failed.sum() == 1  # one camera stops acting once it fails, and stays stopped
    i = int(np.flatnonzero(failed)[0])
    first = int(np.flatnonzero(rec.actions[1:, i] == -1)[0])
    assert (rec.actions[1 + first:, i] == -1).all()
    path = rec.save(tmp_path / "f.npz")
    assert Replay.from_file(path).check() == []
    assert not load_recording(path).cams_present[-1, i]
    from amot_mj.drawing.frames import FrameRenderer

    fr = FrameRenderer(rec.xml, cfg, rec.camera_names, rec.target_names)
    args = (rec.qpos[-1], rec.mocap_pos[-1], rec.coverage_matrix[-1])
    seen, shown = fr.frame(*args), fr.frame(*args, present=rec.cams_present[-1])
    fr.close()
    assert shown.shape == seen.shape and shown.mean() < seen.mean()  # the failed view dimmed
    # on a config without events, -1 after the reset row is refused as before
    plain = record_rollout(load_config("n6m6", episode_steps=10), "scripted", 5)
    plain.actions[3, 0] = -1
    with pytest.raises(RecordingError, match="not -1 in row 0 and 0..8 after"):
        load_recording(plain.save(tmp_path / "p.npz"))
