"""The hostile inputs whose refusals ``scripts/bench_refusals.py`` times: each a command line or a
library call that must fail with one clear error, and the files they read (`make_files`).

A case is ``(id, kind, payload, says[, wall limit])``: ``kind`` ``cmd`` runs ``python -m amot_mj.commands
*payload``, ``cmd>full`` the same with stdout on ``/dev/full``, ``script`` runs
``scripts/<payload[0]>.py *payload[1:]``, ``lib`` runs the Python
statement ``payload``; ``{d}`` in a payload is the folder of the files. A refusal is exit status
2 with one line ``error: ...`` on stderr (``cmd``, ``script``) or an `amot_mj.errors.AmotError`
(``lib``), and ``says`` in its message.
"""

from __future__ import annotations

import io
import json
import shutil
import zipfile
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]

LOADER_BOMBS = {
    "hfield": '<asset><hfield name="hf" nrow="40000" ncol="40000" size="1 1 1 1"/></asset>',
    "texture": '<asset><texture name="big" type="2d" builtin="checker" rgb1="1 1 1" '
               'rgb2="0 0 0" width="30000" height="30000"/></asset>',
    "memory": '<size memory="50G"/>',
    "reads a file": '<asset><mesh name="m" file="/etc/passwd"/></asset>',
    "include": '<include file="other.xml"/>',
    "replicate": '<worldbody><replicate count="100000"><body/></replicate></worldbody>',
}


def _npz(path: Path, arrays: dict, method=zipfile.ZIP_DEFLATED) -> None:
    with zipfile.ZipFile(path, "w", method) as z:
        for k, v in arrays.items():
            buf = io.BytesIO()
            np.save(buf, v, allow_pickle=False)
            z.writestr(f"{k}.npy", buf.getvalue())


def _alias_bomb(levels: int = 8) -> str:
    s = "&a0 [1,1,1,1,1,1,1,1,1,1]"
    for i in range(1, levels + 1):
        s = f"&a{i} [" + s + "," + ",".join([f"*a{i - 1}"] * 9) + "]"
    return s


def make_files(d: Path) -> None:
    """Every file the cases read, under ``d``: a small recording and its hostile variants,
    policy files with bad descriptions or weights, run folders, configs and sweep files."""
    import torch

    from amot_mj.config import load_config
    from amot_mj.marl.common import save_checkpoint
    from amot_mj.render.recording import record_rollout
    from amot_mj.runtime.progress import ProgressLog
    from amot_mj.runtime.run_folders import prepare_run

    rec = d / "r.npz"
    record_rollout(load_config("n4m5", episode_steps=4), "greedy", 1_000_000).save(rec)
    with np.load(rec, allow_pickle=False) as z:
        base = {k: z[k] for k in z.files}
    a = dict(base)  # a consistent zip bomb: 200,001 rows of zeros
    cfg = json.loads(str(a["config_json"]))
    cfg["episode_steps"] = 200_000
    a["config_json"] = np.array(json.dumps(cfg))
    for k in ("qpos", "mocap_pos", "ctrl", "assignment", "coverage_matrix", "vdm2c", "m2c",
              "coverage"):
        a[k] = np.zeros((200_001, *a[k].shape[1:]), a[k].dtype)
    a["actions"] = np.zeros((200_001, a["actions"].shape[1]), np.int64)
    a["actions"][0] = -1
    _npz(d / "bomb.npz", a)
    _npz(d / "bz.npz", base, zipfile.ZIP_BZIP2)
    for name, extra in LOADER_BOMBS.items():
        a = dict(base, xml=np.array(str(base["xml"]).replace("</mujoco>", extra + "</mujoco>")))
        _npz(d / f"xml_{name.replace(' ', '_')}.npz", a)
    _npz(d / "fovy.npz", dict(base, xml=np.array(str(base["xml"]).replace('fovy="33.75"',
                                                                          'fovy="60"'))))
    for key, value in (("vdm2c", 5.0), ("coverage", -3.0), ("m2c", 0.5)):
        arr = base[key].copy()
        arr[2] = value
        _npz(d / f"metric_{key}.npz", dict(base, **{key: arr}))
    raw = bytearray(rec.read_bytes())  # every member flagged encrypted
    for sig, at in ((b"PK\x01\x02", 8), (b"PK\x03\x04", 6)):
        i = raw.find(sig)
        while i >= 0:
            raw[i + at] |= 0x1
            i = raw.find(sig, i + 4)
    (d / "encrypted.npz").write_bytes(bytes(raw))

    src = ROOT / "assets" / "policies" / "executors" / "k1"
    meta = json.loads(src.with_suffix(".json").read_text())
    state = torch.load(src.with_suffix(".pt"), weights_only=True)
    policies = {"wide": {"net_arch": [20000, 20000]}, "algo": {"algo": "bogus"},
                "deep": {"net_arch": [64] * 40}, "zero": {"net_arch": [0]},
                "obs": {"observation_space": {"type": "Box", "shape": [10 ** 9], "low": [],
                                              "high": []}},
                "dqn": {"algo": "dqn", "policy": {"class": "pairwise", "n_cameras": 4,
                                                  "n_targets": 5, "hidden": 8}}}
    for name, change in policies.items():
        (d / f"p_{name}.json").write_text(json.dumps({**meta, **change}))
        shutil.copy(src.with_suffix(".pt"), d / f"p_{name}.pt")
    key = next(k for k, v in state.items() if v.is_floating_point())
    v = state[key]
    for how, t in (("half", v.half()), ("double", v.double()),
                   ("nan", v.clone().fill_(float("nan"))), ("inf", v.clone().fill_(float("inf")))):
        torch.save({**state, key: t}, d / f"w_{how}.pt")
        shutil.copy(src.with_suffix(".json"), d / f"w_{how}.json")
    for key, value in (("num_timesteps", -5), ("n_envs", 0), ("n_envs", "2")):
        with zipfile.ZipFile(d / f"sb3_{key}_{value}.zip", "w") as z:
            z.writestr("data", json.dumps({"num_timesteps": 10, "n_envs": 2, key: value}))
            z.writestr("policy.pth", b"x")
    mappo = d / "mappo"  # a MAPPO policy folder claiming 40,000 hidden units
    shutil.copytree(ROOT / "assets" / "policies" / "mappo" / "n4m5", mappo)
    desc = next(mappo.glob("*.json"))
    desc.write_text(json.dumps({**json.loads(desc.read_text()), "hidden": 40000}))

    for name, how in (("no_ck", "ck"), ("no_rec", "rec"), ("steps", "steps"), ("total", "")):
        run = d / "runs" / name
        prepare_run(run, {"kind": "t", "seed": 0}, resume=False)
        log = ProgressLog(run, 100, show=False, tensorboard=False)
        for s in range(10, 41, 10):
            log.episode(s, 1.0, 0.5)
        save_checkpoint(run, {"episodes": 1}, 40, 1.0)
        if how == "steps":
            old = (run / "checkpoints" / "latest.json").read_text()
            save_checkpoint(run, {"episodes": 2}, 60, 2.0)
        log.close()
        if how == "ck":
            (run / "checkpoints" / "latest.pt").unlink()
        elif how == "rec":
            (run / "checkpoints" / "latest.json").unlink()
        elif how == "steps":
            (run / "checkpoints" / "latest.json").write_text(old)
    for done in ("done", "done/k2", "held"):
        (d / "runs" / done).mkdir(parents=True, exist_ok=True)
        (d / "runs" / done / "config.json").write_text("{}")

    (d / "deep.json").write_text("[" * 100_000 + "]" * 100_000)
    with open(d / "big.json", "wb") as fh:
        fh.truncate(65 * 2 ** 20)
    (d / "neg.yaml").write_text("episode_steps: -5\n")
    (d / "escape.yaml").write_text("name: ../../../x\n")
    (d / "dup.yaml").write_text("n_cameras: 4\nn_targets: 5\nn_cameras: 6\n")
    (d / "empty.yaml").write_text("")
    (d / "strmounts.yaml").write_text('mounts: ["00", "01", "02", "03"]\n')
    (d / "alias.yaml").write_text(f"mounts: {_alias_bomb()}\n")
    (d / "alias2.yaml").write_text("name: x\nfovx_deg: &f 60\nfovy_deg: *f\n")
    (d / "sweep_alias.yaml").write_text(f"name: bomb\npresets: [n4m5]\nseeds: {_alias_bomb()}\n")
    (d / "sweep_root.yaml").write_text("name: s\nruns_dir: /\npresets: [n4m5]\nseeds: [0]\n"
                                       "methods: {mappo: {total_steps: 64}}\n")
    many = "[" + ", ".join(["1.0"] * 30000) + "]"
    (d / "many_values.yaml").write_text("mounts: [" + ", ".join([many] * 4) + "]\n")
    (d / "huge_str.yaml").write_text("n_cameras: 4\nbeta: '" + "x" * 100000 + "'\n")
    row = "[" + ", ".join(["1.0"] * 2000) + "]"
    (d / "huge_mounts.yaml").write_text("n_cameras: 4\nmounts: [" + ", ".join([row] * 4) + "]\n")
    (d / "afile").write_text("x")
    (d / "root").mkdir()
    (d / "root" / "link").symlink_to(d)
    shutil.copy(ROOT / "sweeps" / "smoke.yaml", d / "smoke.yaml")
    (d / "torn").mkdir() or (d / "torn" / ".lock").write_text("[" * 60000)  # a torn record
    (d / "sweep_override.yaml").write_text(
        "name: s\npresets: [n4m5]\nseeds: [0]\nvalidation: {every: 200, episodes: 1}\n"
        "methods: {mappo: {total_steps: 640, args: {eval_every: 7}}}\n")


ENV = "from amot_mj.envs import MultiCameraEnv as M; env = M('n4m5'); "
MP = "from amot_mj.policies import make_policy as mp; "
LC = "from amot_mj.config import load_config as lc; "
LR = "from amot_mj.render.recording import load_recording as lr; "
LP = "from amot_mj.policies.io import load_policy as lp; "
PR = "from amot_mj.runtime.run_folders import prepare_run as pr; "
META = {"kind": "t", "seed": 0}
REMOTE_S = 5.0  # a remote storage's refusal: its probe waits up to 3 s for an answer


def cases() -> list[tuple[str, str, object, str]]:
    """Every case (see the module text): the refusals of the reliability tests, then the
    findings of the hostile-input probe."""
    out = []
    for name in ["../../../x", "a/b", "..", ".", "", "a b", "x\0y", "é", "a" * 129]:
        out.append((f"name {name[:12]!r}", "lib", "from amot_mj.paths import check_name; "
                    f"check_name({name!r}, '--run-name')", "--run-name"))
        out.append((f"config name {name[:12]!r}", "lib", LC + f"lc('n4m5', name={name!r})",
                    "name"))
    out += [("config file name escapes", "lib", LC + "lc('{d}/escape.yaml')", "name"),
            ("under: ..", "lib", "from amot_mj.paths import under; under('{d}/root', '../x')",
             "outside"),
            ("under: a link out", "lib", "from amot_mj.paths import under; "
             "under('{d}/root', 'link', 'x')", "outside")]
    for s in ("train_executor", "train_coordinator", "train_marl"):
        out.append((f"{s} --run-name ../escaped", "script",
                    [s, "--runs-dir", "{d}/r", "--run-name", "../escaped"], "--run-name"))
    out += [("recording: zip bomb", "lib", LR + "lr('{d}/bomb.npz')", "zip bomb"),
            ("recording: bzip2", "lib", LR + "lr('{d}/bz.npz')", "compression method")]
    for name in LOADER_BOMBS:
        out.append((f"recording xml: {name}", "lib",
                    LR + f"lr('{{d}}/xml_{name.replace(' ', '_')}.npz')", name))
    out += [("recording: xml and config disagree", "lib", LR + "lr('{d}/fovy.npz')", "fovy")]
    for key in ("vdm2c", "coverage", "m2c"):
        out.append((f"recording: {key} out of range", "lib", LR + f"lr('{{d}}/metric_{key}.npz')",
                    key))
    for name, says in (("wide", "net_arch"), ("algo", "algo"), ("dqn", "PPO policy"),
                       ("deep", "net_arch"), ("zero", "net_arch"), ("obs", "observation_space")):
        out.append((f"policy description: {name}", "lib", LP + f"lp('{{d}}/p_{name}')", says))
    for how, says in (("half", "float16"), ("nan", "NaN"), ("inf", "NaN"), ("double", "float64")):
        out.append((f"policy weights: {how}", "lib", LP + f"lp('{{d}}/w_{how}')", says))
    for key, value in (("num_timesteps", -5), ("n_envs", 0), ("n_envs", "2")):
        out.append((f"sb3 checkpoint: {key}={value!r}", "lib",
                    "from amot_mj.policies.sb3_checkpoints import _sb3_data_keys as k; "
                    f"k('{{d}}/sb3_{key}_{value}.zip')", key))
    out += [
        ("json nested 100001 deep", "lib", "from amot_mj.io import read_json; "
         "read_json('{d}/deep.json', 'table')", "nested"),
        ("config json nested", "lib", "from amot_mj.config import from_json; "
         "from_json('[' * 100000 + ']' * 100000)", "nested"),
        ("json of 65 MB", "lib", "from amot_mj.io import read_json; "
         "read_json('{d}/big.json', 'table')", "bytes, more than"),
        ("json: a folder", "lib", "from amot_mj.io import read_json; read_json('{d}', 't')",
         "directory"),
        ("a billion worlds", "lib", "from amot_mj.envs.warp import BatchedMultiCameraEnv as B; "
         "B('n4m5', 10 ** 9)", "num_worlds"),
        ("2^20 worlds", "lib", "from amot_mj.envs.warp import BatchedMultiCameraEnv as B; "
         "B('n4m5', 2 ** 20)", "free"),
        ("batched env on cuda", "lib", "from amot_mj.envs.warp import BatchedMultiCameraEnv as "
         "B; B('n4m5', 2, 'cuda')", "device"),
        ("batched env with occluders", "lib", "from amot_mj.envs.warp import "
         "BatchedMultiCameraEnv as B; B('n4m5-occ', 2)", "occluders"),
        ("resume: record without checkpoint", "lib",
         PR + f"pr('{{d}}/runs/no_ck', {META}, True, 'latest.pt')", "latest.json"),
        ("resume: checkpoint without record", "lib",
         PR + f"pr('{{d}}/runs/no_rec', {META}, True, 'latest.pt')", "record is missing"),
        ("resume: checkpoint and record disagree", "lib",
         PR + f"pr('{{d}}/runs/steps', {META}, True, 'latest.pt')", "holds step 60"),
        ("resume: other --total-steps", "lib", "from amot_mj.runtime.progress import "
         "ProgressLog as P; P('{d}/runs/total', 200, start=40, show=False, tensorboard=False)",
         "--total-steps 100"),
    ]
    out += _script_cases() + _config_cases() + _finding_cases()
    return out


def _script_cases() -> list:
    rows = [
        ("record", ["--seed", "-1"], "--seed"), ("record", ["--out", "{d}"], "directory"),
        ("render", ["--seed", "-1"], "--seed"), ("render", ["--fps", "-1"], "--fps"),
        ("render", ["--fps", "0"], "--fps"), ("render", ["--fps", "100000"], "--fps"),
        ("render", ["--still-out", "{d}/a.png"], "--still"),
        ("render", ["--out", "{d}"], "directory"),
        ("render", ["{d}/r.npz", "--set", "episode_steps=5"], "a recording keeps its own"),
        ("replay", ["{d}/r.npz", "--step", "1", "--camera", "rig0/cam0", "--out", "{d}"],
         "directory"),
        ("train_marl", ["--device", "cuda", "--runs-dir", "{d}/r"], "--device cuda"),
        ("train_marl", ["--device", "bogus", "--runs-dir", "{d}/r"], "--device"),
        ("train_marl", ["--preset", "n4m5-occ", "--backend", "warp", "--runs-dir", "{d}/r"],
         "occluders"),
        ("train_coordinator", ["--n-steps", "1", "--batch-size", "1", "--n-envs", "1",
                               "--runs-dir", "{d}/r"], "--n-steps"),
        ("train_coordinator", ["--hidden", "0", "--runs-dir", "{d}/r"], "--hidden"),
        ("train_executor", ["--preset", "{d}/neg.yaml", "--runs-dir", "{d}/r"], "episode_steps"),
        ("bench", ["--steps", "0"], "--steps"), ("bench", ["--repeats", "0"], "--repeats"),
        ("bench", ["--batched", "--num-worlds", "0"], "--num-worlds"),
        ("bench", ["--batched", "--device", "cuda"], "--device cuda"),
        ("plot_curves", ["--runs-dir", "{d}", "--table", "{d}/deep.json", "--out", "{d}/f.png"],
         "nested"),
        ("plot_curves", ["--runs-dir", "{d}/missing", "--out", "{d}/f.png"], "--runs-dir"),
        ("plot_rmse", ["{d}/deep.json", "--out", "{d}/f.png"], "nested"),
        ("plot_rmse", ["{d}/deep.json", "--out", "{d}"], "directory"),
        ("ship_policies", ["--runs-dir", "{d}/missing", "--dest", "{d}/dest"], "--runs-dir"),
        ("ship_policies", ["--storage", "{d}", "--dest", "{d}/dest"], "give --sweep"),
        ("evaluate", ["--no-such-flag", "1"], "unrecognized arguments"),
        ("train_marl", ["--total-steps", "many", "--runs-dir", "{d}/r"], "invalid int value"),
        ("sweep", [], "required: sweep"),
        ("evaluate", ["--method", "greedy", "--preset", "{d}/huge_str.yaml", "--episodes", "1"],
         "characters left out"),
        ("evaluate", ["--method", "greedy", "--preset", "{d}/huge_mounts.yaml", "--episodes",
                      "1"], "characters left out"),
        ("evaluate", ["--episodes", "x" * 5000], "lists the arguments"),
    ]
    return [(f"{name} {' '.join(a)[:40]}", "script", [name, *a], says) for name, a, says in rows]


def _config_cases() -> list:
    rows = [("dup.yaml", "twice"), ("empty.yaml", "empty"), ("strmounts.yaml", "mounts"),
            ("alias.yaml", "alias *a0"), ("alias2.yaml", "alias *f")]
    out = [(f"config file {f}", "lib", LC + f"lc('{{d}}/{f}')", says) for f, says in rows]
    out += [("config mounts of strings", "lib", "from amot_mj.config import Config; "
             "Config(mounts=(('0', '0'), (100, 0), (100, 100), (0, 100)))", "mounts"),
            ("sweep alias bomb", "lib", "from amot_mj.sweep import load_sweep; "
             "load_sweep('{d}/sweep_alias.yaml')", "alias"),
            ("--set alias bomb", "cmd", ["evaluate", "--methods", "greedy", "--episodes", "1",
                                         "--set", f"mounts={_alias_bomb()}"], "alias *a0"),
            ("yaml value under an override", "lib", LC + "lc('{d}/neg.yaml', episode_steps=200)",
             "episode_steps=-5")]
    for over, says in (("episode_steps=10 ** 400", "episode_steps is out of range"),
                       ("mounts=[[0, 10 ** 400], [1, 2], [3, 4], [5, 6]]", "mounts"),
                       ("pan_range_deg='05'", "pan_range_deg"),
                       ("pan_range_deg={-90: 'a', 90: 'b'}", "pan_range_deg"),
                       ("mounts=[{0: 'a', 50: 'b'}] * 4", "mounts"),
                       ("occluders=[{'kind': [1]}]", "kind box or pillar"),
                       ("occluders=[{'kind': 'pillar', 'x': '50', 'y': True, 'radius': 2, "
                        "'height': 3}]", "must be numbers")):
        out.append((f"config {over[:30]}", "lib", LC + f"lc('n4m5', {over})", says))
    out += [("storage: a file", "lib", "from amot_mj.storage import RunStore; "
             "RunStore('{d}/afile')", "is a file"),
            ("storage: s3:// alone", "lib", "from amot_mj.storage import canonical; "
             "canonical('s3://')", "names no bucket")]
    return out


def _finding_cases() -> list:
    train = ["--total-steps", "4000", "--n-envs", "2", "--hidden", "8", "--no-progress"]
    box = "{'kind': 'box', 'x': 20, 'y': 20, 'hx': 1, 'hy': 1, 'height': 3}"
    out = [
        ("1. a second writer of a run folder", "cmd",
         ["train-marl", *train, "--runs-dir", "{d}/runs", "--run-name", "held", "--resume"],
         "is in use"),
        ("2. MARL policy.json of 40,000 hidden", "cmd",
         ["evaluate", "--methods", "mappo", "--path", "{d}/mappo", "--episodes", "1"], "hidden"),
        ("3. evaluate --rerun /proc/nope", "cmd", ["evaluate", "--methods", "greedy",
                                                   "--episodes", "1", "--rerun", "/proc/nope"],
         "--rerun: cannot write in /proc"),
        ("3. render --rerun /proc/x.rrd", "cmd", ["render", "--method", "greedy", "--rerun",
                                                  "/proc/x.rrd"], "cannot write in /proc"),
        ("4. load_recording: encrypted member", "lib", LR + "lr('{d}/encrypted.npz')",
         "is encrypted"),
        ("4. replay: encrypted member", "cmd", ["replay", "{d}/encrypted.npz"], "is encrypted"),
        ("4. render: encrypted member", "cmd", ["render", "{d}/encrypted.npz", "--out",
                                                "{d}/x.mp4"], "is encrypted"),
        *[(f"5. make_policy({m!r}, env, bogus=1)", "lib", [ENV, MP + f"mp({m!r}, env, bogus=1)"],
           "bogus") for m in ("hrl", "mappo", "maddpg", "mappo_bc", "scripted", "greedy")],
        ("6. train-executor --k 1 1", "cmd", ["train-executor", "--k", "1", "1"],
         "more than once"),
        ("7. --storage memory://", "cmd", ["sweep", "{d}/smoke.yaml", "--storage",
                                           "memory://amot/runs"], "memory://"),
        ("7. --upload-every nan", "cmd", ["sweep", "{d}/smoke.yaml", "--storage", "{d}/st",
                                          "--upload-every", "nan"], "finite"),
        ("7. --upload-every inf", "cmd", ["sweep", "{d}/smoke.yaml", "--storage", "{d}/st",
                                          "--upload-every", "inf"], "finite"),
        ("8. --storage a folder no one may write", "cmd",
         ["sweep", "{d}/smoke.yaml", "--storage", "/sys/fs/runs"], "cannot write in /sys/fs"),
        ("8. --storage /proc/nope", "cmd", ["sweep", "{d}/smoke.yaml", "--storage",
                                            "/proc/nope"], "cannot write in /proc"),
        ("8. --storage gs:// without credentials", "cmd",
         ["sweep", "{d}/smoke.yaml", "--storage", "gs://amot-mj-no-such-bucket/runs"],
         "--storage gs://", REMOTE_S),
        ("8. --storage s3:// without credentials", "cmd",
         ["sweep", "{d}/smoke.yaml", "--storage", "s3://amot-mj-no-such-bucket/runs"],
         "--storage s3://", REMOTE_S),
        ("9. make_policy('greedy', None)", "lib", MP + "mp('greedy', None)", "env must be"),
        ("9. make_policy('greedy', 'n4m5')", "lib", MP + "mp('greedy', 'n4m5')", "env must be"),
        ("9. make_policy('greedy', ExecutorEnv)", "lib", MP + "from amot_mj.envs import "
         "ExecutorEnv; mp('greedy', ExecutorEnv('n4m5', 1))", "env must be"),
        ("9. make_policy path=123", "lib", [ENV, MP + "mp('hrl', env, path=123)"], "path must"),
        ("9. make_policy path=bytes", "lib", [ENV, MP + "mp('hrl', env, path=b'x')"],
         "path must"),
        ("9. make_policy name=['hrl']", "lib", [ENV, MP + "mp(['hrl'], env)"], "name must"),
        ("9. MultiCameraEnv(5)", "lib", "from amot_mj.envs import MultiCameraEnv; "
         "MultiCameraEnv(5)", "cfg must be"),
        ("10. stdout to a full disk", "cmd>full", ["list", "fields"], "no space left"),
        ("10. a 100 KB preset name", "cmd", ["evaluate", "--methods", "greedy", "--preset",
                                             "p" * 100_000], "preset"),
        ("occluder 1e300 high", "lib", LC + "lc('n4m5', occluders=[{'kind': 'box', 'x': 20, "
         "'y': 20, 'hx': 5, 'hy': 5, 'height': 1e300}])", "is over"),
        ("10,000 occluders", "lib", LC + f"lc('n4m5', occluders=[{box}] * 10000)",
         "10000 entries"),
        ("an occluder over a camera mount", "lib", LC + "lc('n4m5', occluders=[{'kind': 'box', "
         "'x': 50, 'y': 5, 'hx': 5, 'hy': 5, 'height': 3}])", "covers the mount"),
        ("runs_dir: / in a sweep file", "lib", "from amot_mj.sweep import load_sweep; "
         "load_sweep('{d}/sweep_root.yaml')", "runs_dir"),
        ("'..' in a file:// URI", "cmd", ["sweep", "{d}/smoke.yaml", "--storage",
                                          "file:///tmp/a/../b"], "'..'"),
        ("train-marl --lr nan", "cmd", ["train-marl", "--lr", "nan"], "finite"),
        ("train-coordinator: no executors", "cmd",
         ["train-coordinator", "--executors", "{d}/none"], "no executor models"),
        ("train-marl over a finished run", "cmd",
         ["train-marl", "--runs-dir", "{d}/runs", "--run-name", "done"], "exists"),
        ("train-executor --resume of nothing", "cmd",
         ["train-executor", "--runs-dir", "{d}/runs", "--run-name", "new", "--resume"],
         "no config.json"),
    ]
    long = "{d}/" + "a" * 300  # a name longer than the file system's 255 bytes
    for c in (["evaluate", "--out", long + "/x.json"], ["evaluate", "--rerun", long + ".rrd"],
              ["record", "--out", long + ".npz"], ["replay", long + ".npz"],
              ["train-marl", "--runs-dir", long], ["sweep", "{d}/smoke.yaml", "--results", long],
              ["sweep", "{d}/smoke.yaml", "--storage", long]):
        out.append((f"a 300-character name: {c[0]} {c[-2] if len(c) > 2 else 'FILE'}", "cmd",
                    c, "255"))
    out += [("a torn lock record, the lock held", "lib",
             ["import fcntl; f = open('{d}/torn/.lock', 'a'); fcntl.flock(f, fcntl.LOCK_EX)",
              "from amot_mj.locks import acquire; acquire('{d}/torn')"], "lock"),
            ("a method's eval_every beside the validation", "lib", "from amot_mj.sweep import "
             "load_sweep; load_sweep('{d}/sweep_override.yaml')", "validation"),
            ("CoordinatorEnv(executor=5)", "lib", ["from amot_mj.envs import CoordinatorEnv as C",
                                                   "C('n4m5', executor=5)"], "executor"),
            ("env.reset(seed='x')", "lib", [ENV, "env.reset(seed='x')"], "seed"),
            ("env.step(None)", "lib", [ENV + "env.reset(seed=0)", "env.step(None)"], "action")]
    return out
