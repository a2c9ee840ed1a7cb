"""Hostile input, refused with one clear error: names that would escape their folder, loaders
whose input would exhaust memory, resume that would lose work, script arguments that used to
print tracebacks or be accepted silently, and inputs that used to be refused wrongly."""

import importlib.util
import io
import json
import subprocess
import sys
import zipfile
from pathlib import Path

import numpy as np
import pytest
import torch

from amot_mj.cli import run_main
from amot_mj.config import Config, load_config
from amot_mj.errors import AmotError, ConfigError, FileFormatError, UsageError
from amot_mj.io import read_json
from amot_mj.paths import PathError, check_name, under
from amot_mj.render.recording import RecordingError, load_recording, record_rollout

ROOT = Path(__file__).resolve().parents[1]


def script(name):
    spec = importlib.util.spec_from_file_location(f"script_{name}", ROOT / "scripts" / f"{name}.py")
    mod = importlib.util.module_from_spec(spec)
    sys.modules[spec.name] = mod  # dataclasses look their module up there
    spec.loader.exec_module(mod)
    return mod


def refused(capsys, name, *args, fragment=""):
    """``scripts/<name>.py args`` returns 2 with one line ``error: ...`` holding ``fragment``.
    Given pytest's ``capfd``, what native libraries write to the descriptors counts too."""
    rc = run_main(script(name).main, [str(a) for a in args])
    err = capsys.readouterr().err.strip().splitlines()
    assert rc == 2 and len(err) == 1 and err[0].startswith("error: "), (rc, err)
    assert fragment in err[0], err[0]
    return err[0]


# ---- 1. the path rule ----
@pytest.mark.parametrize("name", ["../../../x", "a/b", "..", ".", "", "a b", "x\0y", "é", "a" * 129])
def test_names_that_are_not_plain_are_refused(name):
    with pytest.raises(PathError):
        check_name(name, "--run-name")
    with pytest.raises(ConfigError, match="plain name"):
        load_config("n4m5", name=name)


def test_config_file_name_escaping_is_refused(tmp_path):
    f = tmp_path / "c.yaml"
    f.write_text("name: ../../../x\n")
    with pytest.raises(ConfigError, match="name"):
        load_config(f)
    assert load_config("n4m5", name="my-preset_2.v1").name == "my-preset_2.v1"


def test_under_refuses_escapes_and_links(tmp_path):
    (tmp_path / "root").mkdir()
    assert under(tmp_path / "root", "a", "b") == (tmp_path / "root" / "a" / "b").resolve()
    with pytest.raises(PathError, match="outside"):
        under(tmp_path / "root", "../x")
    (tmp_path / "root" / "link").symlink_to(tmp_path)
    with pytest.raises(PathError, match="outside"):
        under(tmp_path / "root", "link", "x")


@pytest.mark.parametrize("name", ["train_executor", "train_coordinator", "train_marl"])
def test_training_scripts_refuse_run_names_that_escape(capsys, tmp_path, name):
    refused(capsys, name, "--runs-dir", tmp_path / "runs", "--run-name", "../escaped",
            fragment="--run-name")
    assert not (tmp_path / "escaped").exists() and not (tmp_path / "runs").exists()


# ---- 2. loaders within budgets ----
def peak_rss_of(code: str) -> dict:
    """Run ``code`` (which sets ``out``) in a fresh interpreter: its result and the growth of
    its peak RSS (bytes) from just before the code."""
    prog = ("import json, resource, sys\nimport amot_mj.render.recording, amot_mj.policies.io, "
            "amot_mj.envs.warp\nbase = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss\n"
            f"{code}\nout['rss_growth'] = (resource.getrusage(resource.RUSAGE_SELF).ru_maxrss - "
            "base) * 1024\nprint(json.dumps(out))")
    res = subprocess.run([sys.executable, "-c", prog], capture_output=True, text=True, cwd=ROOT,
                         timeout=300)
    assert res.returncode == 0, res.stderr
    return json.loads(res.stdout.strip().splitlines()[-1])


TRY = ("try:\n    {call}\n    out = {{'error': None}}\nexcept Exception as e:\n"
       "    out = {{'error': type(e).__name__ + ': ' + str(e)}}")


@pytest.fixture(scope="module")
def small_recording(tmp_path_factory):
    path = tmp_path_factory.mktemp("rec") / "r.npz"
    record_rollout(load_config("n4m5", episode_steps=4), "greedy", 1_000_000).save(path)
    return path


def npz_arrays(path):
    with np.load(path, allow_pickle=False) as z:
        return {k: z[k] for k in z.files}


def write_npz(path, arrays):
    with zipfile.ZipFile(path, "w", zipfile.ZIP_DEFLATED) as z:
        for k, v in arrays.items():
            buf = io.BytesIO()
            np.save(buf, v, allow_pickle=False)
            z.writestr(f"{k}.npy", buf.getvalue())
    return path


def consistent_bomb(src, path, rows):
    """A recording whose every header, shape and config agree, of ``rows`` rows of zeros:
    small on disk, large decompressed."""
    a = npz_arrays(src)
    cfg = json.loads(str(a["config_json"]))
    cfg["episode_steps"] = rows - 1
    a["config_json"] = np.array(json.dumps(cfg))
    for k in ("qpos", "mocap_pos", "ctrl", "assignment", "coverage_matrix", "vdm2c", "m2c",
              "coverage"):
        a[k] = np.zeros((rows, *a[k].shape[1:]), a[k].dtype)
    a["actions"] = np.zeros((rows, a["actions"].shape[1]), np.int64)
    a["actions"][0] = -1
    return write_npz(path, a)


def test_consistent_zip_bomb_is_refused_before_decompressing(small_recording, tmp_path):
    path = consistent_bomb(small_recording, tmp_path / "bomb.npz", 200_001)
    info = zipfile.ZipFile(path).infolist()
    assert sum(i.file_size for i in info) > 60 * 2 ** 20 > 50 * path.stat().st_size
    out = peak_rss_of(TRY.format(call=f"amot_mj.render.recording.load_recording({str(path)!r})"))
    assert out["error"] and "zip bomb" in out["error"], out
    assert out["rss_growth"] < 200 * 2 ** 20, out


def test_other_compression_methods_are_refused(small_recording, tmp_path):
    a = npz_arrays(small_recording)
    path = tmp_path / "bz.npz"
    with zipfile.ZipFile(path, "w", zipfile.ZIP_BZIP2) as z:
        for k, v in a.items():
            buf = io.BytesIO()
            np.save(buf, v)
            z.writestr(f"{k}.npy", buf.getvalue())
    with pytest.raises(RecordingError, match="compression method"):
        load_recording(path)


HFIELD = '<asset><hfield name="hf" nrow="40000" ncol="40000" size="1 1 1 1"/></asset>'
TEXTURE = ('<asset><texture name="big" type="2d" builtin="checker" rgb1="1 1 1" rgb2="0 0 0" '
           'width="30000" height="30000"/></asset>')


@pytest.mark.parametrize("extra,fragment", [
    (HFIELD, "hfield"), (TEXTURE, "texture"),
    ('<size memory="50G"/>', "memory"),
    ('<asset><mesh name="m" file="/etc/passwd"/></asset>', "reads a file"),
    ('<include file="other.xml"/>', "include"),
    ('<worldbody><replicate count="100000"><body/></replicate></worldbody>', "replicate"),
])
def test_model_sizes_are_refused_before_mujoco_compiles(small_recording, tmp_path, extra, fragment):
    a = npz_arrays(small_recording)
    a["xml"] = np.array(str(a["xml"]).replace("</mujoco>", extra + "\n</mujoco>"))
    path = write_npz(tmp_path / "x.npz", a)
    out = peak_rss_of(TRY.format(call=f"amot_mj.render.recording.load_recording({str(path)!r})"))
    assert out["error"] and out["error"].startswith("RecordingError") and fragment in out["error"]
    assert out["rss_growth"] < 200 * 2 ** 20, out


def test_xml_and_config_must_agree(small_recording, tmp_path):
    a = npz_arrays(small_recording)
    xml = str(a["xml"])
    assert 'fovy="33.75"' in xml
    a["xml"] = np.array(xml.replace('fovy="33.75"', 'fovy="60"'))
    with pytest.raises(RecordingError, match="fovy"):
        load_recording(write_npz(tmp_path / "fovy.npz", a))


@pytest.mark.parametrize("key,value", [("vdm2c", 5.0), ("coverage", -3.0), ("m2c", 0.5)])
def test_metric_shares_outside_their_range_are_refused(small_recording, tmp_path, key, value):
    a = npz_arrays(small_recording)
    a[key] = a[key].copy()
    a[key][2] = value
    with pytest.raises(RecordingError, match=key):
        load_recording(write_npz(tmp_path / "m.npz", a))


@pytest.fixture(scope="module")
def executor_policy(tmp_path_factory):
    import shutil

    d = tmp_path_factory.mktemp("pol")
    for ext in (".pt", ".json"):
        shutil.copy(ROOT / "assets" / "policies" / "executors" / f"k1{ext}", d / f"k1{ext}")
    return d / "k1"


def test_a_20000_wide_network_is_refused_before_torch_builds_it(executor_policy, tmp_path):
    meta = json.loads(executor_policy.with_suffix(".json").read_text())
    stem = tmp_path / "coordinator"
    stem.with_suffix(".json").write_text(json.dumps({**meta, "net_arch": [20000, 20000]}))
    stem.with_suffix(".pt").write_bytes(executor_policy.with_suffix(".pt").read_bytes())
    out = peak_rss_of(TRY.format(call=f"amot_mj.policies.io.load_policy({str(stem)!r})"))
    assert out["error"] and out["error"].startswith("PolicyLoadError") and "net_arch" in out["error"]
    assert out["rss_growth"] < 200 * 2 ** 20, out


@pytest.mark.parametrize("change,fragment", [
    ({"algo": "bogus", "policy": {"class": "pairwise", "n_cameras": 4, "n_targets": 5,
                                  "hidden": 8}}, "algo"),
    ({"algo": "dqn", "policy": {"class": "pairwise", "n_cameras": 4, "n_targets": 5,
                                "hidden": 8}}, "PPO policy"),
    ({"net_arch": [64] * 40}, "net_arch"),
    ({"net_arch": [0]}, "net_arch"),
    ({"observation_space": {"type": "Box", "shape": [10 ** 9], "low": [], "high": []}},
     "observation_space"),
])
def test_bad_network_descriptions(executor_policy, tmp_path, change, fragment):
    from amot_mj.policies.io import PolicyLoadError, load_policy

    meta = json.loads(executor_policy.with_suffix(".json").read_text())
    stem = tmp_path / "p"
    stem.with_suffix(".json").write_text(json.dumps({**meta, **change}))
    stem.with_suffix(".pt").write_bytes(executor_policy.with_suffix(".pt").read_bytes())
    with pytest.raises(PolicyLoadError, match=fragment):
        load_policy(stem)


@pytest.mark.parametrize("how,fragment", [("half", "float16"), ("nan", "NaN"), ("inf", "NaN"),
                                          ("double", "float64")])
def test_weights_nan_inf_or_other_precision_are_refused(executor_policy, tmp_path, how, fragment):
    from amot_mj.policies.io import PolicyLoadError, load_policy

    state = torch.load(executor_policy.with_suffix(".pt"), weights_only=True)
    key = next(k for k, v in state.items() if v.is_floating_point())
    v = state[key]
    state[key] = {"half": v.half(), "double": v.double(),
                  "nan": v.clone().fill_(float("nan")), "inf": v.clone().fill_(float("inf"))}[how]
    stem = tmp_path / "p"
    stem.with_suffix(".json").write_text(executor_policy.with_suffix(".json").read_text())
    torch.save(state, stem.with_suffix(".pt"))
    with pytest.raises(PolicyLoadError, match=fragment):
        load_policy(stem)


@pytest.mark.parametrize("key,value", [("num_timesteps", -5), ("n_envs", 0), ("n_envs", "2")])
def test_sb3_data_with_bad_counts_is_refused(tmp_path, key, value):
    from amot_mj.policies.io import PolicyLoadError
    from amot_mj.policies.sb3_checkpoints import _sb3_data_keys

    path = tmp_path / "latest.zip"
    with zipfile.ZipFile(path, "w") as z:
        z.writestr("data", json.dumps({"num_timesteps": 10, "n_envs": 2, key: value}))
        z.writestr("policy.pth", b"x")
    with pytest.raises(PolicyLoadError, match=key):
        _sb3_data_keys(path)


def test_json_nested_100000_deep_is_a_clear_error(tmp_path):
    f = tmp_path / "deep.json"
    f.write_text('{"a": ' + "[" * 100_000 + "]" * 100_000 + "}")
    from amot_mj.io import MAX_JSON_DEPTH

    with pytest.raises(FileFormatError, match=f"nested 100001 deep, more than the {MAX_JSON_DEPTH}"):
        read_json(f, "table")
    from amot_mj.config import from_json

    with pytest.raises(ConfigError, match="nested"):
        from_json("[" * 100_000 + "]" * 100_000)


def test_json_that_is_too_large_or_a_folder(tmp_path):
    with pytest.raises(FileFormatError, match="directory"):
        read_json(tmp_path, "table")
    f = tmp_path / "big.json"
    with open(f, "wb") as fh:
        fh.truncate(65 * 2 ** 20)
    with pytest.raises(FileFormatError, match="bytes, more than"):
        read_json(f, "table")


def test_a_billion_worlds_are_refused_at_once():
    out = peak_rss_of(TRY.format(call="amot_mj.envs.warp.BatchedMultiCameraEnv('n4m5', 10 ** 9)"))
    assert out["error"].startswith("UsageError") and "num_worlds" in out["error"], out
    assert out["rss_growth"] < 200 * 2 ** 20, out
    out = peak_rss_of(TRY.format(call="amot_mj.envs.warp.BatchedMultiCameraEnv('n4m5', 2 ** 20)"))
    assert out["error"].startswith("UsageError") and "free" in out["error"], out
    assert out["rss_growth"] < 200 * 2 ** 20, out


# ---- 3. resume reads the checkpoint and its record as one pair ----
def make_run(tmp_path, name="latest.pt", steps=40):
    from amot_mj.marl.common import save_checkpoint
    from amot_mj.runtime.progress import ProgressLog
    from amot_mj.runtime.run_folders import prepare_run

    run = tmp_path / "run"
    meta = {"kind": "t", "seed": 0}
    prepare_run(run, meta, resume=False)
    log = ProgressLog(run, 100, show=False, tensorboard=False)
    for s in range(10, steps + 1, 10):
        log.episode(s, 1.0, 0.5)
    save_checkpoint(run, {"episodes": 1}, steps, 1.0)
    log.episode(steps + 10, 1.0, 0.5)  # after the checkpoint: a rewound run drops it
    return run, meta, log


def test_resume_refuses_a_record_without_its_checkpoint(tmp_path):
    from amot_mj.runtime.run_folders import RunMismatchError, prepare_run

    run, meta, log = make_run(tmp_path)
    log.close()
    (run / "checkpoints" / "latest.pt").unlink()
    with pytest.raises(RunMismatchError, match="latest.pt and its record .*latest.json"):
        prepare_run(run, meta, resume=True, checkpoint="latest.pt")


def test_resume_refuses_a_checkpoint_without_its_record(tmp_path):
    from amot_mj.runtime.run_folders import RunMismatchError, prepare_run

    run, meta, log = make_run(tmp_path)
    log.close()
    (run / "checkpoints" / "latest.json").unlink()
    with pytest.raises(RunMismatchError, match="record is missing"):
        prepare_run(run, meta, resume=True, checkpoint="latest.pt")


def test_resume_refuses_a_checkpoint_and_record_of_different_steps(tmp_path):
    from amot_mj.marl.common import save_checkpoint
    from amot_mj.runtime.run_folders import RunMismatchError, prepare_run

    run, meta, log = make_run(tmp_path)
    old = (run / "checkpoints" / "latest.json").read_text()
    save_checkpoint(run, {"episodes": 2}, 60, 2.0)
    log.close()
    (run / "checkpoints" / "latest.json").write_text(old)
    with pytest.raises(RunMismatchError, match="holds step 60, the record step 40"):
        prepare_run(run, meta, resume=True, checkpoint="latest.pt")


def test_a_kill_between_record_and_rename_rolls_forward(tmp_path):
    from amot_mj.io import staged_path
    from amot_mj.marl.common import save_checkpoint
    from amot_mj.runtime.run_folders import prepare_run

    run, meta, log = make_run(tmp_path)
    ck = run / "checkpoints" / "latest.pt"
    before = ck.read_bytes()
    save_checkpoint(run, {"episodes": 2}, 60, 2.0)
    log.close()
    # as if killed after the record was written but before the rename: staged new, old in place
    staged_path(ck).write_bytes(ck.read_bytes())
    ck.write_bytes(before)
    assert prepare_run(run, meta, resume=True, checkpoint="latest.pt") == ck
    assert torch.load(ck, weights_only=True)["steps"] == 60 and not staged_path(ck).exists()


def test_progress_log_is_on_disk_at_every_checkpoint_and_rewound_on_resume(tmp_path):
    from amot_mj.runtime.progress import ProgressLog

    run, meta, log = make_run(tmp_path)
    rows = (run / "progress.csv").read_text().splitlines()  # read while the log is open
    assert [r.split(",")[0] for r in rows[1:]] == ["10", "20", "30", "40"]
    log.close()
    assert (run / "progress.csv").read_text().count("\n") == 6  # the row after the checkpoint
    ProgressLog(run, 100, start=40, show=False, tensorboard=False).close()
    rows = (run / "progress.csv").read_text().splitlines()
    assert [r.split(",")[0] for r in rows[1:]] == ["10", "20", "30", "40"]


def test_resume_with_another_total_steps_is_refused(tmp_path):
    from amot_mj.runtime.progress import ProgressLog
    from amot_mj.runtime.run_folders import RunMismatchError

    run, meta, log = make_run(tmp_path)
    log.close()
    with pytest.raises(RunMismatchError, match="--total-steps 100"):
        ProgressLog(run, 200, start=40, show=False, tensorboard=False)


def test_resume_with_no_checkpoint_says_it_starts_from_zero(tmp_path, capsys):
    from amot_mj.runtime.progress import ProgressLog
    from amot_mj.runtime.run_folders import prepare_run

    run = tmp_path / "run"
    prepare_run(run, {"k": 1}, resume=False)
    log = ProgressLog(run, 100, show=False, tensorboard=False)
    log.episode(10, 1.0, 0.5)
    log.close()
    assert prepare_run(run, {"k": 1}, resume=True) is None
    assert "starts from step 0" in capsys.readouterr().err
    ProgressLog(run, 100, show=False, tensorboard=False).close()
    assert (run / "progress.csv").read_text().count("\n") == 1  # the header alone


# ---- 5. every script argument: one line, exit 2 ----
@pytest.mark.parametrize("name,args,fragment", [
    ("record", ["--seed", "-1"], "--seed"),
    ("record", ["--out", "{tmp}"], "directory"),
    ("render", ["--seed", "-1"], "--seed"),
    ("render", ["--fps", "-1"], "--fps"),
    ("render", ["--fps", "0"], "--fps"),
    ("render", ["--fps", "100000"], "--fps"),
    ("render", ["--still-out", "{tmp}/a.png"], "--still"),
    ("render", ["--out", "{tmp}"], "directory"),
    ("render", ["{rec}", "--set", "episode_steps=5"], "a recording keeps its own"),
    ("replay", ["{rec}", "--step", "1", "--camera", "rig0/cam0", "--out", "{tmp}"], "directory"),
    ("train_marl", ["--device", "cuda", "--runs-dir", "{tmp}/r"], "--device cuda"),
    ("train_marl", ["--device", "bogus", "--runs-dir", "{tmp}/r"], "--device"),
    ("train_marl", ["--preset", "n4m5-occ", "--backend", "warp", "--runs-dir", "{tmp}/r"],
     "occluders"),
    ("train_coordinator", ["--n-steps", "1", "--batch-size", "1", "--n-envs", "1",
                           "--runs-dir", "{tmp}/r"], "--n-steps"),
    ("train_coordinator", ["--hidden", "0", "--runs-dir", "{tmp}/r"], "--hidden"),
    ("train_executor", ["--preset", "{tmp}/neg.yaml", "--runs-dir", "{tmp}/r"], "episode_steps"),
    ("bench", ["--steps", "0"], "--steps"),
    ("bench", ["--repeats", "0"], "--repeats"),
    ("bench", ["--batched", "--num-worlds", "0"], "--num-worlds"),
    ("bench", ["--batched", "--device", "cuda"], "--device cuda"),
    ("plot_curves", ["--runs-dir", "{tmp}", "--table", "{tmp}/deep.json", "--out", "{tmp}/f.png"],
     "nested"),
    ("plot_curves", ["--runs-dir", "{tmp}/missing", "--out", "{tmp}/f.png"], "--runs-dir"),
    ("plot_rmse", ["{tmp}/deep.json", "--out", "{tmp}/f.png"], "nested"),
    ("plot_rmse", ["{tmp}/deep.json", "--out", "{tmp}"], "directory"),
    ("ship_policies", ["--runs-dir", "{tmp}/missing", "--dest", "{tmp}/dest"], "--runs-dir"),
    ("ship_policies", ["--storage", "{tmp}", "--dest", "{tmp}/dest"], "give --sweep"),
    ("evaluate", ["--no-such-flag", "1"], "unrecognized arguments: --no-such-flag"),  # argparse's
    ("train_marl", ["--total-steps", "many", "--runs-dir", "{tmp}/r"], "invalid int value"),
    ("sweep", [], "required: sweep"),
])
def test_script_errors_are_one_line(capfd, tmp_path, small_recording, name, args, fragment):
    import torch.cuda

    if "cuda" in args and torch.cuda.is_available():
        pytest.skip("this machine has a CUDA device")
    (tmp_path / "deep.json").write_text("[" * 100_000 + "]" * 100_000)
    (tmp_path / "neg.yaml").write_text("episode_steps: -5\n")
    args = [a.replace("{tmp}", str(tmp_path)).replace("{rec}", str(small_recording)) for a in args]
    refused(capfd, name, *args, fragment=fragment)
    assert not (tmp_path / "r").exists() and not (tmp_path / "dest").exists()


def test_a_folder_given_for_a_file_is_one_line(capsys, tmp_path):
    def main(argv):
        open(tmp_path, "w")  # noqa: SIM115 - IsADirectoryError, a user's path
    assert run_main(main, []) == 2
    assert capsys.readouterr().err.startswith("error: ")


# ---- 6. silent acceptance ----
def test_yaml_duplicate_keys_empty_files_and_string_mounts(tmp_path):
    f = tmp_path / "c.yaml"
    f.write_text("n_cameras: 4\nn_targets: 5\nn_cameras: 6\n")
    with pytest.raises(ConfigError, match="n_cameras.*twice"):
        load_config(f)
    f.write_text("")
    with pytest.raises(ConfigError, match="empty"):
        load_config(f)
    f.write_text('mounts: ["00", "01", "02", "03"]\n')
    with pytest.raises(ConfigError, match="mounts"):
        load_config(f)
    with pytest.raises(ConfigError, match="mounts"):
        Config(mounts=(("0", "0"), (100, 0), (100, 100), (0, 100)))


def alias_bomb(levels: int = 8) -> str:
    """A few hundred bytes of nested YAML aliases that expand to 10^(levels + 1) values."""
    s = "&a0 [1,1,1,1,1,1,1,1,1,1]"
    for i in range(1, levels + 1):
        s = f"&a{i} [" + s + "," + ",".join([f"*a{i - 1}"] * 9) + "]"
    return s


def test_yaml_aliases_are_refused_in_configs_sweeps_and_set(tmp_path, capsys):
    """An alias bomb (361 bytes, 10^9 values) used to spin for minutes and take gigabytes in
    every YAML reader; aliases are refused at once, with the line."""
    from amot_mj.commands import main as amot
    from amot_mj.sweep import load_sweep

    bomb = alias_bomb()
    assert len(bomb) < 400
    f = tmp_path / "c.yaml"
    f.write_text(f"mounts: {bomb}\n")
    with pytest.raises(ConfigError, match=r"alias \*a0 \(line 1\) is not allowed"):
        load_config(f)
    f.write_text("name: x\nfovx_deg: &f 60\nfovy_deg: *f\n")  # a harmless alias: refused too
    with pytest.raises(ConfigError, match=r"alias \*f \(line 3\)"):
        load_config(f)
    s = tmp_path / "s.yaml"
    s.write_text(f"name: bomb\npresets: [n4m5]\nseeds: {bomb}\n")
    with pytest.raises(ConfigError, match="alias"):
        load_sweep(s)
    assert amot(["evaluate", "--methods", "greedy", "--episodes", "1", "--no-progress", "--set",
                 f"mounts={bomb}"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "alias *a0" in err[0] and "not allowed" in err[0], err


@pytest.mark.parametrize("over,fragment", [
    ({"episode_steps": 10 ** 400}, "episode_steps is out of range"),
    ({"mounts": [[0, 10 ** 400], [1, 2], [3, 4], [5, 6]]}, "mounts"),
    ({"pan_range_deg": "05"}, "pan_range_deg"),
    ({"pan_range_deg": {-90: "a", 90: "b"}}, "pan_range_deg"),
    ({"mounts": [{0: "a", 50: "b"}] * 4}, "mounts"),
    ({"occluders": [{"kind": [1]}]}, "kind box or pillar"),
    ({"occluders": [{"kind": "pillar", "x": "50", "y": True, "radius": 2, "height": 3}]},
     "must be numbers"),
])
def test_huge_numbers_and_coercions_are_refused(over, fragment):
    """400-digit integers used to raise OverflowError; strings, mappings and bools used to be
    read as coordinates."""
    with pytest.raises(ConfigError, match=fragment):
        load_config("n4m5", **over)


def test_storage_that_cannot_hold_runs_is_refused(tmp_path):
    from amot_mj.storage import RunStore, canonical

    (tmp_path / "afile").write_text("x")
    with pytest.raises(UsageError, match="is a file"):
        RunStore(tmp_path / "afile")
    with pytest.raises(UsageError, match="names no bucket"):
        canonical("s3://")


def test_a_yaml_value_is_checked_even_when_an_override_replaces_it(tmp_path):
    f = tmp_path / "c.yaml"
    f.write_text("episode_steps: -5\n")
    with pytest.raises(ConfigError, match="episode_steps=-5"):
        load_config(f, episode_steps=200)


@pytest.fixture(scope="module")
def batch():
    from amot_mj.envs.warp import BatchedMultiCameraEnv

    return BatchedMultiCameraEnv(load_config("n4m5", episode_steps=5), np.int64(2))


def test_batched_env_checks(batch):
    from amot_mj.envs.warp import BatchedMultiCameraEnv

    fresh = BatchedMultiCameraEnv("n4m5", 1)
    with pytest.raises(RuntimeError, match="reset"):
        fresh.step(np.zeros((1, 4), np.int64))
    for seed in (1.5, -1, True, "1"):
        with pytest.raises(UsageError, match="seed"):
            batch.reset(seed=seed)
    batch.reset(seed=np.int64(3))
    obs, *_ = batch.step(np.full((2, 4), 4, np.int8))  # int8 actions are integers too
    assert obs.shape == (2, 4, 15)
    good_grid = batch.grid_idx[0].cpu().numpy()
    xy = np.full((5, 2), 50.0)
    with pytest.raises(UsageError, match="grid_idx"):
        batch.set_state(0, good_grid + 1000, xy, xy)
    with pytest.raises(UsageError, match="waypoints"):
        batch.set_state(0, good_grid, xy, np.full((5, 2), np.nan))
    with pytest.raises(UsageError, match="waypoints"):
        batch.set_waypoints(0, np.full((5, 2), np.nan))
    with pytest.raises(UsageError, match="world"):
        batch.set_waypoints(5, xy)
    batch.set_state(0, good_grid, xy, xy)
    assert torch.isfinite(batch.step(np.zeros((2, 4), np.int64))[0]).all()


def test_batched_env_on_a_missing_gpu_is_a_project_error():
    from amot_mj.envs.warp import BatchedMultiCameraEnv

    if torch.cuda.is_available():
        pytest.skip("this machine has a CUDA device")
    for device in ("cuda", "cuda:3", "tpu"):
        with pytest.raises(AmotError, match="device"):
            BatchedMultiCameraEnv("n4m5", 2, device)
    with pytest.raises(ConfigError, match="occluders"):
        BatchedMultiCameraEnv("n4m5-occ", 2)



def test_an_error_quoting_a_huge_value_stays_a_short_line(tmp_path, capsys):
    """A config whose value is huge (here a 100,000-character string, or four mounts of 2,000
    numbers each) is refused in one line of bounded length; one of 120,000 numbers is refused
    from its count of values, before a value is built."""
    from amot_mj.cli import one_line, run_main
    from amot_mj.commands.evaluate import main

    bad = tmp_path / "huge.yaml"
    bad.write_text("mounts: [" + ", ".join(["[" + ", ".join(["1.0"] * 30000) + "]"] * 4) + "]\n")
    with pytest.raises(ConfigError, match="more than 10000 values"):
        load_config(bad)
    row = "[" + ", ".join(["1.0"] * 2000) + "]"
    for text in ("n_cameras: 4\nbeta: '" + "x" * 100000 + "'\n",
                 "n_cameras: 4\nmounts: [" + ", ".join([row] * 4) + "]\n"):
        bad.write_text(text)
        assert run_main(main, ["--method", "greedy", "--preset", str(bad), "--episodes", "1"]) == 2
        err = capsys.readouterr().err
        assert err.startswith("error: ") and err.count("\n") == 1 and len(err) < 1400, len(err)
        assert "characters left out" in err
    msg = "x" * 5000 + " fix: do this"
    short = one_line(ValueError(msg))
    assert short.startswith("x" * 100) and short.endswith("fix: do this") and len(short) < 1300
    assert one_line(ValueError("short  \n message")) == "short message"


def test_run_main_keeps_the_meaning_of_system_exit(capsys):
    """sys.exit() is success, sys.exit(n) is n, sys.exit("text") is an error line and 1; an
    argparse error quoting a huge value is one bounded line."""
    import sys

    from amot_mj.cli import run_main
    from amot_mj.commands.evaluate import main

    assert run_main(lambda argv: sys.exit(), []) == 0
    assert run_main(lambda argv: sys.exit(3), []) == 3
    assert run_main(lambda argv: sys.exit("it broke"), []) == 1
    assert capsys.readouterr().err == "error: it broke\n"
    assert run_main(main, ["--episodes", "x" * 5000]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and len(err) < 1400 and err.endswith("lists the arguments\n")


def test_no_gl_is_one_line_for_the_commands_and_an_exception_for_a_program(tmp_path):
    """A missing MUJOCO_GL backend: the commands print one line with the fix and exit 2; a
    user's program that imports amot_mj gets GLUnavailableError."""
    import os
    import subprocess
    import sys

    env = {**os.environ, "MUJOCO_GL": "no-such-backend"}
    for cmd in ([sys.executable, "-m", "amot_mj.commands", "--help"],
                [sys.executable, str(ROOT / "scripts" / "evaluate.py"), "--help"]):
        out = subprocess.run(cmd, capture_output=True, text=True, env=env, timeout=120, cwd=tmp_path)
        assert out.returncode == 2 and out.stderr.count("\n") == 1, out.stderr
        assert out.stderr.startswith("error: MuJoCo could not set up offscreen OpenGL") \
            and "MUJOCO_GL=egl" in out.stderr
    lib = subprocess.run([sys.executable, "-c", "import amot_mj"], capture_output=True,
                         text=True, env=env, timeout=120, cwd=tmp_path)
    assert lib.returncode == 1 and "amot_mj.errors.GLUnavailableError" in lib.stderr
