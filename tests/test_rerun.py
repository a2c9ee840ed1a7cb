"""Interactive replay with Rerun: an episode written to .rrd and read back with Rerun's dataframe
API (headless), the scripts' --rerun, and the errors for a missing extra or a bad recording."""

import importlib.util
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from amot_mj.cli import run_main
from amot_mj.config import load_config
from amot_mj.errors import UsageError
from amot_mj.render import rerun as rrd
from amot_mj.render import rerun_cli
from amot_mj.render.recording import Recorder, RecordingError, record_rollout

rr = pytest.importorskip("rerun", reason="the viz extra (rerun-sdk) is not installed")
pytest.importorskip("datafusion", reason="reading .rrd back needs rerun-sdk[catalog]")

ROOT = Path(__file__).resolve().parents[1]
STEPS = 50
F32 = float(np.finfo(np.float32).eps)


def script(name: str):
    """scripts/<name>.py as a module (its main runs in this process)."""
    key = f"amot_mj_script_{name}"
    if key not in sys.modules:
        spec = importlib.util.spec_from_file_location(key, ROOT / "scripts" / f"{name}.py")
        mod = importlib.util.module_from_spec(spec)
        sys.modules[key] = mod  # dataclasses look their module up
        spec.loader.exec_module(mod)
    return sys.modules[key]


@pytest.fixture(scope="module")
def episode(tmp_path_factory):
    """A 50-step n6m6-occ episode of the hierarchy: its recording, the env's infos per row, and
    the .rrd written from the recording, loaded back."""
    cfg = load_config("n6m6-occ", episode_steps=STEPS)
    rec, infos = run_recorded(cfg, "hrl", 1_000_003)
    path = tmp_path_factory.mktemp("rrd") / "hrl.rrd"
    stats = rrd.write_rrd(rec, path)
    store = rr.chunk.RrdReader(path).stream().collect()
    return cfg, rec, infos, stats, store


def test_file_is_complete_for_the_rerun_tools(episode):
    """`rerun rrd verify` (the CLI of the pinned version) accepts it; the footer is there."""
    path = episode[3]["path"]
    out = subprocess.run([sys.executable, "-m", "rerun", "rrd", "verify", path],
                         capture_output=True, text=True, timeout=120)
    assert out.returncode == 0 and "verified without error" in out.stdout + out.stderr, out
    assert len(rr.chunk.RrdReader(path).store()) == len(episode[4])  # reads the manifest


def run_recorded(cfg, method, seed):
    """(recording, the env's per-row infos) of one episode."""
    from amot_mj.envs import MultiCameraEnv
    from amot_mj.evaluate import run_episode
    from amot_mj.policies import make_policy

    env = MultiCameraEnv(cfg)
    policy = make_policy(method, env)
    recorder, infos = Recorder(method, seed), []

    def on_step(env, policy, actions, info, met):
        recorder.on_step(env, policy, actions, info, met)
        infos.append(dict(info[env.possible_agents[0]]))

    run_episode(env, policy, seed, on_step=on_step)
    env.close()
    return recorder.recording(), infos


def table(store, entity, index="step"):
    """The rows of one entity on a timeline, as {column: list}, sorted by the index."""
    t = store.reader(index=index, contents=entity).to_arrow_table()
    if index is not None:
        t = t.sort_by(index)
    return {name.split(":", 1)[-1] if ":" in name else name: t.column(name).to_pylist()
            for name in t.column_names}


def column(store, entity, component, index="step"):
    rows = table(store, entity, index)
    return rows[component], rows.get(index)


def test_every_camera_and_target_is_there_with_every_step(episode):
    cfg, rec, _, stats, store = episode
    assert stats["rows"] == STEPS + 1 and stats["bytes"] > 0
    names = [rrd.camera_entity(c) for c in rec.camera_names] + \
            [rrd.target_entity(t) for t in rec.target_names]
    assert len(names) == 12
    dt = cfg.timestep * cfg.substeps
    for e in names:
        rows = table(store, e)
        assert rows["step"] == list(range(STEPS + 1)), e  # the reset row, then 50 steps
        sim = np.array([x.total_seconds() for x in table(store, e, "sim_time")["sim_time"]])
        np.testing.assert_allclose(sim, np.arange(STEPS + 1) * dt, atol=1e-9)


def test_camera_poses_equal_the_recordings(episode):
    from amot_mj.render.replay import Replay

    _, rec, _, _, store = episode
    replay = Replay(rec)  # dm_control's physics of the recording, independently of the writer
    for cam in rec.camera_names:
        rows = table(store, rrd.camera_entity(cam))
        trans = np.array([r[0] for r in rows["Transform3D:translation"]])
        mats = np.array([np.reshape(r[0], (3, 3)).T for r in rows["Transform3D:mat3x3"]])
        xpos = np.array([replay.seek(t).named.data.cam_xpos[cam].copy()
                         for t in range(STEPS + 1)])
        xmat = np.array([replay.seek(t).named.data.cam_xmat[cam].reshape(3, 3).copy()
                         for t in range(STEPS + 1)])
        np.testing.assert_allclose(trans, xpos, rtol=F32, atol=F32 * 100)  # metres, arena 100
        np.testing.assert_allclose(mats, xmat, rtol=0, atol=F32)
        assert np.ptp(mats, axis=0).max() > 0.01, f"{cam} never moved in 50 steps"
        pan, _ = column(store, f"/pan_tilt/{cam}/pan", "Scalars:scalars")
        want = [np.degrees(replay.joint_angles(t)[cam][0]) for t in range(STEPS + 1)]
        np.testing.assert_allclose([p[0] for p in pan], want, rtol=1e-12)


def test_pinhole_has_the_cameras_fovy_and_render_aspect(episode):
    cfg, rec, _, _, store = episode
    for cam in rec.camera_names:
        rows = table(store, f"{rrd.camera_entity(cam)}/image", index=None)
        K = np.reshape(rows["Pinhole:image_from_camera"][0][0], (3, 3)).T  # column-major
        w, h = rows["Pinhole:resolution"][0][0]
        assert (w, h) == (cfg.render_width, cfg.render_height)
        fovy = 2 * np.degrees(np.arctan(h / 2 / K[1, 1]))
        assert fovy == pytest.approx(cfg.fovy_deg, rel=1e-6)
        assert K[0, 0] == K[1, 1] and (K[0, 2], K[1, 2]) == (w / 2, h / 2)
        assert rows["Pinhole:camera_xyz"][0][0] == list(rr.ViewCoordinates.RUB.as_arrow_array()
                                                        .to_pylist()[0])


def test_target_positions_and_coverage_colours_equal_the_recordings(episode):
    _, rec, _, _, store = episode
    counts = np.minimum(rec.coverage_matrix.sum(axis=1), 2)
    packed = [int.from_bytes(bytes([*c, 255]), "big") for c in rrd.count_colors()]
    for j, tn in enumerate(rec.target_names):
        rows = table(store, rrd.target_entity(tn))
        pos = np.array([r[0] for r in rows["Points3D:positions"]])
        np.testing.assert_allclose(pos, rec.mocap_pos[:, j], rtol=F32, atol=F32 * 100)
        assert [r[0] for r in rows["Points3D:colors"]] == [packed[c] for c in counts[:, j]]
    assert len(set(counts.ravel())) == 3, "the episode should show all three colours"


def test_vdm2c_m2c_coverage_scalars_equal_the_envs_info(episode):
    _, rec, infos, _, store = episode
    assert len(infos) == STEPS + 1
    for k in ("vdm2c", "m2c", "coverage"):
        vals, steps = column(store, f"/metrics/{k}", "Scalars:scalars")
        assert steps == list(range(STEPS + 1))
        assert [v[0] for v in vals] == [info[k] for info in infos], k  # exactly (float64)


def test_triangulation_is_the_envs_and_drawn_with_a_line_to_the_truth(episode):
    _, rec, infos, _, store = episode
    env_err = np.array([np.where(info["reconstructed"], info["reconstruction_error"], np.nan)
                        for info in infos])  # (T+1, m)
    assert np.isfinite(env_err).sum() > 50
    for j, tn in enumerate(rec.target_names):
        ok = np.isfinite(env_err[:, j])
        vals, steps = column(store, f"/error/{tn}", "Scalars:scalars")
        assert steps == list(np.flatnonzero(ok))
        np.testing.assert_allclose([v[0] for v in vals], env_err[ok, j], rtol=1e-9)
        rows = table(store, f"/world/triangulated/{tn}")
        est = rows["Points3D:positions"]
        assert [len(p) for p in est] == list(ok.astype(int))  # empty where not triangulated
        lines = table(store, f"/world/triangulated/{tn}/error_line")["LineStrips3D:strips"]
        for t in np.flatnonzero(ok):
            (a, b), = lines[t]
            np.testing.assert_allclose(a, rec.mocap_pos[t, j], rtol=F32, atol=F32 * 100)
            np.testing.assert_allclose(b, est[t][0], rtol=0, atol=0)
            assert np.linalg.norm(np.subtract(b, a)) == pytest.approx(env_err[t, j], rel=1e-5,
                                                                       abs=1e-4)
    rmse, steps = column(store, "/metrics/rmse", "Scalars:scalars")
    have = np.isfinite(env_err).any(axis=1)
    assert steps == list(np.flatnonzero(have))
    want = [np.sqrt(np.nanmean(e ** 2)) for e in env_err[have]]
    np.testing.assert_allclose([v[0] for v in rmse], want, rtol=1e-12)


@pytest.mark.parametrize("detector", ["render", "none"])
def test_other_detectors(detector, tmp_path):
    """The render detector (segmentation centroids) triangulates as the env does; with none,
    nothing is triangulated and no such entity is written."""
    rec, infos = run_recorded(load_config("n4m5", episode_steps=4, detector=detector), "greedy", 9)
    ep = rrd.episode_arrays(rec)
    if detector == "none":
        assert ep.estimate is None and ep.error is None
        rrd.write_rrd(rec, tmp_path / "n.rrd")
        store = rr.chunk.RrdReader(tmp_path / "n.rrd").stream().collect()
        cols = store.reader(index="step", contents="/**").to_arrow_table().column_names
        assert not [c for c in cols if c.startswith(("/world/triangulated", "/error",
                                                     "/metrics/rmse"))]
        assert "/metrics/vdm2c:Scalars:scalars" in cols
        return
    env_err = np.array([np.where(info["reconstructed"], info["reconstruction_error"], np.nan)
                        for info in infos])
    assert np.isfinite(env_err).sum() >= 4
    np.testing.assert_allclose(ep.error, env_err, rtol=1e-9)  # NaN where the env has NaN


def test_assignment_lines_run_from_each_camera_to_its_assigned_targets(episode):
    _, rec, _, _, store = episode
    assert rec.has_assignment and rec.assignment[1:].any()
    for i, cam in enumerate(rec.camera_names):
        strips = table(store, f"/world/assignment/{cam}")["LineStrips3D:strips"]
        cam_pos = table(store, rrd.camera_entity(cam))["Transform3D:translation"]
        for t in range(STEPS + 1):
            assigned = np.flatnonzero(rec.assignment[t, i])
            assert len(strips[t]) == len(assigned)
            for (a, b), j in zip(strips[t], assigned, strict=True):
                assert a == cam_pos[t][0]
                np.testing.assert_allclose(b, rec.mocap_pos[t, j], rtol=F32, atol=F32 * 100)


def test_arena_is_static_with_its_occluders(episode):
    cfg, _, _, _, store = episode
    cols = store.reader(index=None, contents="/world/arena/occluders/**").to_arrow_table() \
        .column_names
    boxes = [c for c in cols if c.endswith(":Boxes3D:half_sizes")]
    cylinders = [c for c in cols if c.endswith(":Cylinders3D:radii")]
    n_box = sum(o[0] == "box" for o in cfg.occluders)
    assert (len(boxes), len(cylinders)) == (n_box, len(cfg.occluders) - n_box) == (5, 4)
    temporal = store.reader(index="step", contents="/world/arena/**").to_arrow_table()
    assert temporal.num_rows == 0  # logged once, as static data


def test_images_are_jpeg_views_of_every_camera(tmp_path):
    import cv2

    cfg = load_config("n4m5", episode_steps=4)
    rec = record_rollout(cfg, "greedy", 5)
    stats = rrd.write_rrd(rec, tmp_path / "img.rrd", images=True)
    plain = rrd.write_rrd(rec, tmp_path / "plain.rrd")
    assert stats["bytes"] > plain["bytes"] + 4 * 5 * 5000
    store = rr.chunk.RrdReader(tmp_path / "img.rrd").stream().collect()
    for cam in rec.camera_names:
        rows = table(store, f"{rrd.camera_entity(cam)}/image")
        assert rows["step"] == list(range(5))
        assert set(m[0] for m in rows["EncodedImage:media_type"]) == {"image/jpeg"}
        for blob in rows["EncodedImage:blob"]:
            img = cv2.imdecode(np.frombuffer(bytes(blob[0]), np.uint8), cv2.IMREAD_COLOR)
            assert img.shape == (cfg.render_height, cfg.render_width, 3) and img.std() > 5


def test_missing_rerun_gives_one_line_naming_the_extra(monkeypatch, capsys, tmp_path):
    monkeypatch.setitem(sys.modules, "rerun", None)  # import rerun -> ImportError
    with pytest.raises(rrd.RerunUnavailableError, match=r'pip install -e "\.\[viz\]"'):
        rrd.import_rerun()
    rec = record_rollout(load_config("n4m5", episode_steps=3), "greedy", 1).save(tmp_path / "r.npz")
    for name, argv in [("replay", [str(rec), "--rerun", str(tmp_path / "o.rrd")]),
                       ("render", [str(rec), "--rerun", str(tmp_path / "o.rrd"), "--no-video"]),
                       ("evaluate", ["--methods", "greedy", "--episodes", "1", "--rerun",
                                     str(tmp_path)])]:
        assert run_main(script(name).main, argv) == 2
        err = capsys.readouterr().err
        assert err.count("\n") == 1 and 'pip install -e ".[viz]"' in err, err
        assert "rerun-sdk==0.41.0" in err
    assert not (tmp_path / "o.rrd").exists()


def test_other_rerun_version_is_refused(monkeypatch):
    monkeypatch.setattr(rr, "__version__", "0.40.1")
    with pytest.raises(rrd.RerunUnavailableError, match=r"0\.40\.1 is installed.*viz"):
        rrd.import_rerun()


def test_package_imports_without_rerun():
    code = ("import sys\nsys.modules['rerun'] = None\nimport amot_mj, amot_mj.render.rerun\n"
            "print('ok')")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, cwd=ROOT,
                         timeout=120)
    assert out.returncode == 0 and out.stdout.strip() == "ok", out.stderr


@pytest.mark.parametrize("content, match", [
    (b"PK\x03\x04junk", "corrupt or truncated"),
    (None, "lacks key"),
    (b"not a zip at all", "corrupt or truncated"),
])
def test_corrupt_or_foreign_recording_gets_the_loaders_error(tmp_path, capsys, content, match):
    bad = tmp_path / "bad.npz"
    if content is None:  # a foreign .npz: valid, but not a recording
        np.savez(bad, weights=np.zeros(3))
    else:
        bad.write_bytes(content)
    out = tmp_path / "bad.rrd"
    for name in ("replay", "render"):
        assert run_main(script(name).main, [str(bad), "--rerun", str(out), "--no-video"]
                        if name == "render" else [str(bad), "--rerun", str(out)]) == 2
        err = capsys.readouterr().err
        assert err.count("\n") == 1 and match in err and str(bad) in err, err
    with pytest.raises(RecordingError):
        from amot_mj.render.recording import load_recording

        load_recording(bad)
    assert not out.exists()


def test_bad_output_names_are_refused(tmp_path, capsys):
    rec = record_rollout(load_config("n4m5", episode_steps=2), "greedy", 1).save(tmp_path / "r.npz")
    assert run_main(script("replay").main, [str(rec), "--rerun", str(tmp_path / "o.mp4")]) == 2
    assert "ending in .rrd" in capsys.readouterr().err
    assert run_main(script("replay").main, [str(rec), "--images"]) == 2
    assert "go with --rerun" in capsys.readouterr().err
    assert run_main(script("replay").main, [str(rec), "--check", "--rerun",
                                            str(tmp_path / "o.rrd")]) == 2
    assert "without it" in capsys.readouterr().err


def test_scripts_write_rrd_files(tmp_path, capsys):
    """replay.py converts a recording, render.py writes one beside the MP4, evaluate.py one per
    episode: the same episode as the evaluation's (same seed, same trajectory)."""
    rec = record_rollout(load_config("n4m5", episode_steps=6), "greedy", 1_000_000)
    npz = rec.save(tmp_path / "r.npz")
    assert run_main(script("replay").main, [str(npz), "--rerun", str(tmp_path / "a.rrd")]) == 0
    assert run_main(script("render").main, [str(npz), "--rerun", str(tmp_path / "b.rrd"),
                                            "--out", str(tmp_path / "b.mp4"),
                                            "--no-progress"]) == 0
    assert (tmp_path / "b.mp4").stat().st_size > 0
    results = script("evaluate").main(["--preset", "n4m5", "--methods", "greedy", "--episodes",
                                       "2", "--episode-steps", "6", "--no-progress",
                                       "--rerun", str(tmp_path / "ev")])
    capsys.readouterr()
    files = sorted((tmp_path / "ev").glob("*.rrd"))
    assert [f.name for f in files] == ["greedy_n4m5_seed1000000.rrd", "greedy_n4m5_seed1000001.rrd"]
    for f, want in zip(files, results[0]["per_episode"]["vdm2c"], strict=True):
        store = rr.chunk.RrdReader(f).stream().collect()
        vals, _ = column(store, "/metrics/vdm2c", "Scalars:scalars")
        assert np.mean([v[0] for v in vals[1:]]) == pytest.approx(want, rel=1e-12)
    a = rr.chunk.RrdReader(tmp_path / "a.rrd").stream().collect()
    e = rr.chunk.RrdReader(files[0]).stream().collect()
    assert column(a, "/metrics/vdm2c", "Scalars:scalars") == \
        column(e, "/metrics/vdm2c", "Scalars:scalars")


def test_bench_reports_seconds_and_sizes(capsys):
    """scripts/bench_rerun.py runs and reports (no timing is asserted: the machines are shared)."""
    out = script("bench_rerun").main(["--preset", "n4m5", "--method", "greedy", "--steps", "3",
                                      "--repeats", "1", "--json"])
    assert out["steps"] == 3 and out["convert_s_min"] > 0 and out["rerun_sdk"] == "0.41.0"
    assert out["images_bytes"] > out["bytes"] > 0
    assert '"convert_s_median"' in capsys.readouterr().out


def free_port() -> int:
    import socket

    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def test_serve_hosts_the_web_viewer_on_localhost_and_stops(tmp_path):
    import time
    import urllib.request

    rec = record_rollout(load_config("n4m5", episode_steps=2), "greedy", 1)
    path = rrd.write_rrd(rec, tmp_path / "s.rrd")["path"]
    web, grpc = free_port(), free_port()
    proc = rerun_cli.serve([path], web_port=web, grpc_port=grpc, block=False)
    try:
        page = None
        for _ in range(120):
            try:
                page = urllib.request.urlopen(f"http://127.0.0.1:{web}/", timeout=2).read()
                break
            except OSError:
                assert proc.poll() is None, "the server stopped"
                time.sleep(0.25)
        assert page is not None and b"Rerun" in page
        assert f"127.0.0.1%3A{grpc}" in rerun_cli.viewer_url(web, grpc)
    finally:
        rerun_cli.stop_server(proc)
    assert proc.poll() is not None


def test_serve_on_a_taken_port_says_so(tmp_path):
    import socket

    rec = record_rollout(load_config("n4m5", episode_steps=2), "greedy", 1)
    path = rrd.write_rrd(rec, tmp_path / "s.rrd")["path"]
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        s.listen()
        with pytest.raises(UsageError, match="--web-port"):
            rerun_cli.serve([path], web_port=s.getsockname()[1], grpc_port=free_port())
    with pytest.raises(UsageError, match="no such file"):
        rerun_cli.serve([tmp_path / "none.rrd"])
