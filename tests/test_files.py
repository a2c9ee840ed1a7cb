"""Hostile or broken files: every reader names the file and what is wrong; nothing runs a file,
and nothing allocates what a header merely claims."""

import io
import json
import subprocess
import sys
import tracemalloc
import zipfile
from pathlib import Path

import numpy as np
import pytest
from stable_baselines3 import PPO

from amot_mj.config import load_config
from amot_mj.envs import ExecutorEnv, MultiCameraEnv
from amot_mj.errors import FileFormatError
from amot_mj.io import atomic_write, atomic_write_text, read_json
from amot_mj.policies import make_policy
from amot_mj.policies.io import PolicyLoadError, export_sb3_policy, load_policy
from amot_mj.policies.sb3_checkpoints import safe_sb3_load
from amot_mj.render.recording import KEYS, RecordingError, load_recording, record_rollout

ROOT = Path(__file__).resolve().parents[1]


@pytest.fixture(scope="module")
def rec_arrays(tmp_path_factory):
    rec = record_rollout(load_config("n4m5", episode_steps=40), "greedy", 7)
    path = rec.save(tmp_path_factory.mktemp("rec") / "greedy.npz")
    with np.load(path, allow_pickle=False) as z:
        return {k: z[k] for k in KEYS}


def npy_bytes(arr=None, header=None, payload=b""):
    buf = io.BytesIO()
    if arr is not None:
        np.save(buf, arr, allow_pickle=False)
        return buf.getvalue()
    np.lib.format.write_array_header_1_0(buf, header)
    return buf.getvalue() + payload


def write_npz(path, arrays, raw=None):
    """An .npz from arrays, with some members replaced by raw .npy bytes."""
    with zipfile.ZipFile(path, "w", zipfile.ZIP_DEFLATED) as z:
        for k, v in arrays.items():
            if raw and k in raw:
                continue
            z.writestr(f"{k}.npy", npy_bytes(v))
        for k, b in (raw or {}).items():
            z.writestr(f"{k}.npy", b)
    return path


def refused_with_peak_memory(path, fragment) -> int:
    """Bytes allocated at the peak while ``load_recording(path)`` refuses the file."""
    tracemalloc.start()
    try:
        with pytest.raises(RecordingError, match=fragment):
            load_recording(path)
        return tracemalloc.get_traced_memory()[1]
    finally:
        tracemalloc.stop()


def test_header_claiming_terabytes_is_refused_without_allocating(rec_arrays, tmp_path):
    header = {"descr": "<f8", "fortran_order": False, "shape": (2 ** 40, 8)}  # 64 TiB
    path = write_npz(tmp_path / "huge.npz", rec_arrays,
                     {"qpos": npy_bytes(header=header, payload=b"\0" * 100_000)})
    assert refused_with_peak_memory(path, "qpos") < 20 * 2 ** 20


def test_zip_bomb_is_refused_before_decompressing(rec_arrays, tmp_path):
    # a 200 MB member of zeros that compresses to a few hundred KB, under a small honest header
    header = {"descr": "<f8", "fortran_order": False, "shape": (41, 8)}
    bomb = npy_bytes(header=header, payload=b"\0" * (200 * 2 ** 20))
    path = write_npz(tmp_path / "bomb.npz", rec_arrays, {"qpos": bomb})
    assert path.stat().st_size < 2 * 2 ** 20
    assert refused_with_peak_memory(path, "qpos") < 20 * 2 ** 20


@pytest.mark.parametrize("key,value,fragment", [
    ("format_version", np.array([1, 1]), "format_version"),
    ("format_version", np.array(1.0), "format_version"),
    ("config_json", np.array("5"), "config_json"),
    ("config_json", np.array('{"n_cameras": 99}'), "config_json"),
    ("xml", np.array("<mujoco><worldbody>"), "XML does not compile"),
    ("qpos", np.zeros((41, 3)), "qpos"),
    ("qpos", np.zeros(41), "qpos"),
    ("qpos", np.full((41, 8), np.nan), "NaN"),
    ("camera_names", np.array(["rig0/cam0", "rig1/cam1", "rig2/cam2", "cam77"]), "cam77"),
    ("target_names", np.array(["target0"] * 4), "target_names"),
    ("actions", np.full((41, 4), 12), "actions"),
    ("vdm2c", np.zeros(40), "vdm2c"),
    ("mocap_pos", np.zeros((41, 5, 3), dtype=object), "mocap_pos"),
])
def test_malformed_members_give_one_clear_error(rec_arrays, tmp_path, key, value, fragment):
    arrays = {**rec_arrays, key: value}
    path = tmp_path / "bad.npz"
    if value.dtype == object:
        write_npz(path, arrays, {key: npy_bytes(header={"descr": "|O", "fortran_order": False,
                                                        "shape": value.shape})})
    else:
        write_npz(path, arrays)
    with pytest.raises(RecordingError, match=fragment) as info:
        load_recording(path)
    assert str(path) in str(info.value)


def test_valid_recording_still_loads(rec_arrays, tmp_path):
    rec = load_recording(write_npz(tmp_path / "ok.npz", rec_arrays))
    assert rec.steps == 40 and rec.qpos.shape == (41, 8)
    rec.vdm2c[3] = 0.5  # loaded arrays are ordinary writable arrays


def test_recording_save_to_a_directory_leaves_nothing(rec_arrays, tmp_path):
    rec = load_recording(write_npz(tmp_path / "ok.npz", rec_arrays))
    target = tmp_path / "adir"
    target.mkdir()
    with pytest.raises(RecordingError, match="directory"):
        rec.save(target)
    assert list(target.iterdir()) == [] and not list(tmp_path.glob(".*tmp*"))


def test_atomic_write_cleans_up_on_failure(tmp_path):
    def boom(tmp):
        tmp.write_text("half")
        raise RuntimeError("disk full")

    with pytest.raises(RuntimeError):
        atomic_write(tmp_path / "x.json", boom)
    assert list(tmp_path.iterdir()) == []
    atomic_write_text(tmp_path / "x.json", "{}")
    atomic_write_text(tmp_path / "x.json", '{"a": 1}')
    assert [p.name for p in tmp_path.iterdir()] == ["x.json"]


# ---- JSON metadata and weights ----
@pytest.mark.parametrize("text,fragment", [("{not json", "not valid JSON"), ("[1, 2]", "JSON object"),
                                           ('{"a": 1}', "lacks key")])
def test_read_json_names_the_file(tmp_path, text, fragment):
    f = tmp_path / "meta.json"
    f.write_text(text)
    with pytest.raises(FileFormatError, match=fragment) as info:
        read_json(f, "thing", ("b",))
    assert str(f) in str(info.value)


@pytest.fixture(scope="module")
def exported(tmp_path_factory):
    d = tmp_path_factory.mktemp("pol")
    env = ExecutorEnv(load_config("n4m5"), k=1)
    model = PPO("MlpPolicy", env, n_steps=64, batch_size=64, seed=0, device="cpu",
                policy_kwargs={"net_arch": [8]})
    export_sb3_policy(model, d / "p")
    model.save(d / "ckpt.zip")
    return d, env


@pytest.mark.parametrize("text,fragment", [("{", "not valid JSON"), ('{"algo": "ppo"}', "lacks key"),
                                           ('{"algo": "ppo", "observation_space": 3, '
                                            '"action_space": 3, "activation": "tanh"}',
                                            "malformed")])
def test_malformed_policy_json(exported, tmp_path, text, fragment):
    d, _ = exported
    (tmp_path / "p.pt").write_bytes((d / "p.pt").read_bytes())
    (tmp_path / "p.json").write_text(text)
    with pytest.raises(PolicyLoadError, match=fragment) as info:
        load_policy(tmp_path / "p")
    assert "p.json" in str(info.value)


def test_truncated_policy_inside_sb3_zip(exported, tmp_path):
    d, env = exported
    bad = tmp_path / "ckpt.zip"
    with zipfile.ZipFile(d / "ckpt.zip") as src, zipfile.ZipFile(bad, "w") as dst:
        for item in src.infolist():
            data = src.read(item.filename)
            if item.filename == "policy.pth":
                data = data[: len(data) // 3]
            dst.writestr(item, data)
    with pytest.raises(PolicyLoadError, match="ckpt.zip"):
        safe_sb3_load(PPO, bad, env, {"lr_schedule": 3e-4, "clip_range": 0.2},
                      {"policy_kwargs": {"net_arch": [8]}})


def test_malformed_hierarchy_config(tmp_path):
    from amot_mj.assets import assets_dir

    src = assets_dir() / "policies" / "hrl" / "n4m5"
    for f in src.iterdir():
        (tmp_path / f.name).write_bytes(f.read_bytes())
    meta = json.loads((src / "config.json").read_text())
    meta["executors"] = str(assets_dir() / "policies" / "executors")
    env = MultiCameraEnv(load_config("n4m5"))
    (tmp_path / "config.json").write_text(json.dumps(meta)[:-5])
    with pytest.raises(PolicyLoadError, match="config.json.*not valid JSON"):
        make_policy("hrl", env, path=tmp_path)
    (tmp_path / "config.json").write_text(json.dumps({"executors": "x"}))
    with pytest.raises(PolicyLoadError, match=r"config.json lacks keys? \['config'\]"):
        make_policy("hrl", env, path=tmp_path)
    (tmp_path / "config.json").write_text(json.dumps({**meta, "config": {"n_cameras": "four"}}))
    with pytest.raises(PolicyLoadError):
        make_policy("hrl", env, path=tmp_path)


def test_malformed_marl_policy_files(tmp_path):
    from amot_mj.assets import assets_dir

    src = assets_dir() / "policies" / "mappo" / "n4m5"
    env = MultiCameraEnv(load_config("n4m5"))
    (tmp_path / "policy.pt").write_bytes((src / "policy.pt").read_bytes())
    meta = json.loads((src / "policy.json").read_text())
    (tmp_path / "policy.json").write_text(json.dumps({k: v for k, v in meta.items()
                                                      if k != "hidden"}))
    with pytest.raises(PolicyLoadError, match=r"policy.json lacks keys? \['hidden'\]"):
        make_policy("mappo", env, path=tmp_path)
    (tmp_path / "policy.json").write_text(json.dumps(meta))
    import torch

    torch.save({"critic": {}}, tmp_path / "policy.pt")
    with pytest.raises(PolicyLoadError, match=r"policy.pt lacks keys? \['actor'\]"):
        make_policy("mappo", env, path=tmp_path)


def test_resume_with_broken_run_files(tmp_path):
    from amot_mj.runtime.run_folders import prepare_run

    run = tmp_path / "run"
    meta = {"kind": "executor", "seed": 0}
    prepare_run(run, meta, resume=False)
    (run / "checkpoints").mkdir()
    (run / "checkpoints" / "latest.json").write_text('{"num_timesteps": 5')
    with pytest.raises(FileFormatError, match="latest.json.*not valid JSON"):
        prepare_run(run, meta, resume=True)
    (run / "checkpoints" / "latest.json").write_text('{"wall_s": 1.0}')
    with pytest.raises(FileFormatError, match=r"latest.json lacks keys? \['num_timesteps'\]"):
        prepare_run(run, meta, resume=True)
    (run / "config.json").write_text("nope")
    with pytest.raises(FileFormatError, match="config.json.*not valid JSON"):
        prepare_run(run, meta, resume=True)


def test_broken_best_metrics(tmp_path):
    from amot_mj.train.sb3 import RunCallback

    (tmp_path / "best").mkdir()
    (tmp_path / "best" / "metrics.json").write_text('{"vdm2c": 0.5}')
    with pytest.raises(FileFormatError, match=r"metrics.json lacks keys? \['score'\]"):
        RunCallback(tmp_path, 10, 5, 5, lambda m: {"score": 0.0})


def test_marl_checkpoint_missing_a_key(tmp_path):
    import torch

    from amot_mj.marl.mappo import MAPPOConfig, train_mappo

    cfg = load_config("n4m5", episode_steps=10)
    hp = MAPPOConfig(total_steps=80, n_envs=2, rollout=10, hidden=8, checkpoint_every=20)
    train_mappo(cfg, tmp_path / "r", hp, progress=False, stop_after=40)
    ckpt = tmp_path / "r" / "checkpoints" / "latest.pt"
    state = torch.load(ckpt, weights_only=True)
    del state["optimizer"]
    torch.save(state, ckpt)
    with pytest.raises(FileFormatError, match=r"latest.pt lacks keys? \['optimizer'\]"):
        train_mappo(cfg, tmp_path / "r", hp, resume=True, progress=False)
    state["optimizer"] = {"bogus": 1}
    torch.save(state, ckpt)
    with pytest.raises(FileFormatError, match="latest.pt does not fit"):
        train_mappo(cfg, tmp_path / "r", hp, resume=True, progress=False)


# ---- every script: one line, exit status 2 ----
def script(name, *args, cwd=ROOT):
    return subprocess.run([sys.executable, str(ROOT / "scripts" / name), *map(str, args)],
                          capture_output=True, text=True, cwd=cwd, timeout=300)


def assert_user_error(out, fragment):
    assert out.returncode == 2, out.stdout + out.stderr
    lines = out.stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("error: "), out.stderr
    assert fragment in lines[0], lines[0]


@pytest.fixture(scope="module")
def bad_recordings(rec_arrays, tmp_path_factory):
    d = tmp_path_factory.mktemp("badrec")
    return {
        "xml": write_npz(d / "xml.npz", {**rec_arrays, "xml": np.array("<mujoco><bad")}),
        "narrow": write_npz(d / "narrow.npz", {**rec_arrays, "qpos": rec_arrays["qpos"][:, :3]}),
        "flat": write_npz(d / "flat.npz", {**rec_arrays, "qpos": rec_arrays["qpos"][:, 0]}),
        "camera": write_npz(d / "cam.npz", {**rec_arrays, "camera_names": np.array(
            ["rig0/cam0", "rig1/cam1", "rig2/cam2", "cam77"])}),
    }


@pytest.mark.parametrize("which,fragment", [("xml", "XML does not compile"), ("narrow", "qpos"),
                                            ("flat", "qpos"), ("camera", "cam77")])
def test_render_script_refuses_bad_recordings(bad_recordings, tmp_path, which, fragment):
    out = script("render.py", bad_recordings[which], "--out", tmp_path / "x.mp4", "--no-progress")
    assert_user_error(out, fragment)
    assert not (tmp_path / "x.mp4").exists()


@pytest.mark.parametrize("name,args,fragment", [
    ("evaluate.py", ["--preset", "n9q9"], "unknown preset"),
    ("evaluate.py", ["--episodes", "0", "--no-progress"], "episodes"),
    ("evaluate.py", ["--methods", "nope", "--no-progress"], "invalid choice: 'nope'"),
    ("record.py", ["--method", "greedy", "--preset", "n4m5", "--out", "{tmp}"], "directory"),
    ("train_marl.py", ["--algo", "ppo"], "invalid choice: 'ppo' (choose from 'mappo', 'maddpg')"),
    ("train_executor.py", ["--seed", "900000", "--runs-dir", "{tmp}"], "--seed"),
    ("train_executor.py", ["--bc-centre", "median", "--runs-dir", "{tmp}"], "--bc-centre"),
    ("train_executor.py", ["--bc-centre", "midrange", "--runs-dir", "{tmp}"], "--bc-steps"),
    ("train_executor.py", ["--cover-bonus", "-1", "--runs-dir", "{tmp}"], "executor_cover_bonus"),
    ("train_coordinator.py", ["--total-steps", "0", "--runs-dir", "{tmp}"], "--total-steps"),
    ("replay.py", ["{tmp}/missing.npz"], "does not exist"),
    ("table.py", ["--episodes", "0", "--presets", "n4m5", "--methods", "greedy",
                  "--out", "{tmp}/t"], "episodes"),
    ("plot_curves.py", ["--runs-dir", "{tmp}", "--table", "{tmp}/broken.json",
                        "--out", "{tmp}/f.png"], "broken.json"),
])
def test_scripts_print_one_line_and_exit_2(name, args, fragment, tmp_path):
    (tmp_path / "broken.json").write_text("{")
    out = script(name, *[a.replace("{tmp}", str(tmp_path)) for a in args])
    assert_user_error(out, fragment)


@pytest.mark.slow
def test_training_script_run_folder_errors(tmp_path):
    common = ["--k", "1", "--runs-dir", tmp_path, "--total-steps", "64", "--n-envs", "1",
              "--episode-steps", "20", "--eval-episodes", "1", "--net-arch", "4", "--no-progress"]
    assert script("train_executor.py", *common).returncode == 0
    assert_user_error(script("train_executor.py", *common), "exists")
    assert_user_error(script("train_executor.py", *common[:-2], "8", "--no-progress", "--resume"),
                      "other settings")
    (tmp_path / "executors" / "k1" / "checkpoints" / "latest.json").write_text("{")
    assert_user_error(script("train_executor.py", *common, "--resume"), "latest.json")
