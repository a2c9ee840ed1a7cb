"""Hostile inputs that were once accepted, ran for minutes or ended in a third-party traceback,
each refused now with one clear error: a second writer of a run folder, a policy file claiming
a huge network, unwritable outputs, encrypted recording members, unknown or wrong-typed library
arguments, repeated arguments, storages of other schemes or out of reach, OS errors, unbounded
occluders and ignored sweep fields, and training refusals that waited for torch.

Each test drives the public interface only (the command line or the library's entry points), so
that it says what a user sees."""

from __future__ import annotations

import json
import os
import shutil
import subprocess
import sys
import time
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
SMOKE = str(ROOT / "sweeps" / "smoke.yaml")


def env() -> dict:
    return {**os.environ, "PYTHONPATH": str(ROOT), "MUJOCO_GL": "egl"}


def amot(*args, timeout=120, cwd=None, **kw) -> subprocess.CompletedProcess:
    """``amot-mj ARGS`` in a fresh interpreter."""
    return subprocess.run([sys.executable, "-m", "amot_mj.commands", *map(str, args)],
                          capture_output=True, text=True, timeout=timeout, env=env(), cwd=cwd,
                          **kw)


def one_line_refusal(res: subprocess.CompletedProcess, says: str) -> None:
    err = res.stderr.strip().splitlines()
    assert res.returncode == 2 and len(err) == 1 and err[0].startswith("error: "), \
        (res.returncode, res.stderr[-2000:])
    assert says in err[0], err[0]


def test_1_a_second_writer_of_a_run_folder_is_refused(tmp_path):
    """The concurrent-resume reproducer: while one training writes a run folder, the same
    command with --resume stops at once instead of training over it."""
    train = ["train-marl", "--total-steps", "400000", "--n-envs", "2", "--hidden", "8",
             "--checkpoint-every", "400", "--runs-dir", tmp_path, "--run-name", "x",
             "--no-progress"]
    first = subprocess.Popen([sys.executable, "-m", "amot_mj.commands", *map(str, train)],
                             env=env(), cwd=tmp_path, stdout=subprocess.DEVNULL,
                             stderr=subprocess.DEVNULL)
    try:
        t0 = time.time()
        while not (tmp_path / "x" / "config.json").exists():
            assert first.poll() is None and time.time() - t0 < 120, "the first run did not start"
            time.sleep(0.1)
        second = amot(*train, "--resume", timeout=60, cwd=tmp_path)
        one_line_refusal(second, "is in use")
        assert f"pid {first.pid}" in second.stderr
        assert first.poll() is None, "the first run was disturbed"
    finally:
        first.kill()
        first.wait()


def test_2_a_marl_policy_file_claiming_40000_hidden_units_is_refused_at_once(tmp_path):
    """Refused from its description, in a child limited to 4 GB of address space: building the
    claimed network (6 GB) would fail there instead of being refused."""
    dst = tmp_path / "mappo"
    shutil.copytree(ROOT / "assets" / "policies" / "mappo" / "n4m5", dst)
    desc = next(dst.glob("*.json"))
    desc.write_text(json.dumps({**json.loads(desc.read_text()), "hidden": 40000}))
    code = ("import resource, sys; resource.setrlimit(resource.RLIMIT_AS, (4 << 30, 4 << 30))\n"
            "from amot_mj.envs import MultiCameraEnv\nfrom amot_mj.policies import make_policy\n"
            "from amot_mj.policies.io import PolicyLoadError\n"
            f"try:\n    make_policy('mappo', MultiCameraEnv('n4m5'), path={str(dst)!r})\n"
            "except PolicyLoadError as e:\n    print('refused:', e)\n")
    res = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                         timeout=120, env=env())
    assert res.returncode == 0 and "refused:" in res.stdout and "hidden 40000" in res.stdout, \
        res.stdout + res.stderr[-1500:]
    # the command checks the folder's description before it builds an env or imports torch
    code = ("import sys\nfrom amot_mj.policies.marl import check_policy_folder\n"
            "from amot_mj.policies.io import PolicyLoadError\n"
            f"try:\n    check_policy_folder('mappo', {str(dst)!r}, 'n4m5')\n"
            "except PolicyLoadError as e:\n    print('refused:', e)\n"
            "print('torch' in sys.modules, 'amot_mj.envs.multi_camera' in sys.modules)\n")
    res = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                         timeout=120, env=env())
    assert "hidden 40000" in res.stdout and res.stdout.split()[-2:] == ["False", "False"], \
        res.stdout + res.stderr[-1500:]
    res = amot("evaluate", "--methods", "greedy", "mappo", "--path", str(dst), "--episodes", "1",
               "--no-progress")
    one_line_refusal(res, "hidden 40000")
    assert "VDM2C" not in res.stdout  # refused before Greedy's evaluation ran


def test_3_a_rerun_file_in_an_unwritable_folder_is_refused_before_the_evaluation():
    res = amot("evaluate", "--methods", "greedy", "--episodes", "1", "--no-progress",
               "--rerun", "/proc/nope")
    one_line_refusal(res, "--rerun: cannot write in /proc")
    assert "VDM2C" not in res.stdout


def test_4_an_encrypted_recording_member_is_named(tmp_path):
    from amot_mj.config import load_config
    from amot_mj.errors import AmotError
    from amot_mj.render.recording import load_recording, record_rollout

    rec = tmp_path / "r.npz"
    record_rollout(load_config("n4m5", episode_steps=3), "greedy", 1_000_000).save(rec)
    raw = bytearray(rec.read_bytes())
    for sig, at in ((b"PK\x01\x02", 8), (b"PK\x03\x04", 6)):
        i = raw.find(sig)
        while i >= 0:
            raw[i + at] |= 0x1  # the "encrypted" flag
            i = raw.find(sig, i + 4)
    bad = tmp_path / "encrypted.npz"
    bad.write_bytes(bytes(raw))
    with pytest.raises(AmotError, match="encrypted"):
        load_recording(bad)
    one_line_refusal(amot("replay", bad), "encrypted")


@pytest.mark.parametrize("method", ["hrl", "mappo", "maddpg", "mappo_bc", "scripted"])
def test_5_make_policy_refuses_an_unknown_option(method):
    from amot_mj.envs import MultiCameraEnv
    from amot_mj.errors import UsageError
    from amot_mj.policies import make_policy

    with pytest.raises(UsageError, match="bogus"):
        make_policy(method, MultiCameraEnv("n4m5"), bogus=1)


def test_6_a_repeated_k_is_refused_before_any_training(tmp_path):
    res = amot("train-executor", "--k", "1", "1", "--total-steps", "256", "--n-envs", "1",
               "--runs-dir", tmp_path / "runs", "--no-progress", timeout=300)
    one_line_refusal(res, "more than once")
    assert not (tmp_path / "runs").exists()


@pytest.mark.parametrize("args, says", [
    (["--storage", "memory://amot/runs"], "memory:// is not a storage"),
    (["--storage", "{tmp}/st", "--upload-every", "nan"], "--upload-every"),
    (["--storage", "{tmp}/st", "--upload-every", "inf"], "--upload-every"),
])
def test_7_a_storage_of_another_scheme_and_nan_intervals_are_refused(tmp_path, args, says):
    args = [a.replace("{tmp}", str(tmp_path)) for a in args]
    res = amot("sweep", SMOKE, *args, "--no-train", "--no-report", "--results",
               tmp_path / "res", cwd=tmp_path)
    one_line_refusal(res, says)


@pytest.mark.parametrize("storage, says, within", [
    ("/sys/fs/runs", "cannot write in /sys/fs", 5), ("/proc/nope", "cannot write in /proc", 5),
    ("gs://amot-mj-no-such-bucket/runs", "--storage gs://", 5),
    ("s3://amot-mj-no-such-bucket/runs", "--storage s3://", 5)])
def test_8_an_unwritable_or_unreachable_storage_is_refused_before_ray(tmp_path, storage, says,
                                                                      within):
    if storage.startswith("/sys") and not Path("/sys/fs").is_dir():
        pytest.skip("no /sys/fs here")
    code = ("import json, sys, time\nfrom amot_mj.commands import main\nt0 = time.time()\n"
            "rc = main(sys.argv[1:])\n"
            "print(json.dumps([rc, time.time() - t0, 'ray' in sys.modules]))")
    res = subprocess.run([sys.executable, "-c", code, "sweep", SMOKE, "--storage", storage,
                          "--results", str(tmp_path / "res")], capture_output=True, text=True,
                         timeout=120, env={**env(), "HOME": str(tmp_path)}, cwd=tmp_path)
    rc, took, ray = json.loads(res.stdout.strip().splitlines()[-1])
    assert rc == 2 and says in res.stderr and res.stderr.count("\n") == 1, res.stderr[-1500:]
    assert not ray and took < within, (took, ray)


@pytest.mark.parametrize("call, says", [
    ("make_policy('greedy', None)", "env must be"),
    ("make_policy('greedy', 'n4m5')", "env must be"),
    ("make_policy('greedy', ExecutorEnv('n4m5', 1))", "env must be"),
    ("make_policy('hrl', MultiCameraEnv('n4m5'), path=123)", "path must be"),
    ("make_policy('hrl', MultiCameraEnv('n4m5'), path=b'x')", "path must be"),
    ("make_policy(['hrl'], MultiCameraEnv('n4m5'))", "name must be"),
    ("MultiCameraEnv(5)", "cfg must be"),
])
def test_9_a_wrong_typed_library_argument_is_a_usage_error(call, says):
    from amot_mj.envs import ExecutorEnv, MultiCameraEnv  # noqa: F401 - used by the call
    from amot_mj.errors import UsageError
    from amot_mj.policies import make_policy  # noqa: F401 - used by the call

    with pytest.raises(UsageError, match=says):
        eval(call)  # noqa: S307 - the calls above


def test_10_os_errors_end_in_one_line():
    res = amot("evaluate", "--methods", "greedy", "--episodes", "1", "--preset", "p" * 100_000)
    one_line_refusal(res, "preset")
    assert len(res.stderr) < 1400
    with open("/dev/full", "w") as full:
        res = subprocess.run([sys.executable, "-m", "amot_mj.commands", "list", "fields"],
                             stdout=full, stderr=subprocess.PIPE, text=True, timeout=120,
                             env=env())
    assert res.returncode == 2 and res.stderr.count("\n") == 1, res.stderr[-1500:]
    assert res.stderr.startswith("error: no space left"), res.stderr


@pytest.mark.parametrize("occluders, says", [
    ([{"kind": "box", "x": 20, "y": 20, "hx": 5, "hy": 5, "height": 1e300}], "height"),
    ([{"kind": "box", "x": 20, "y": 20, "hx": 1, "hy": 1, "height": 3}] * 10_000, "10000"),
    ([{"kind": "box", "x": 50, "y": 5, "hx": 5, "hy": 5, "height": 3}], "mount"),
])
def test_smaller_unbounded_occluders_are_refused(occluders, says):
    from amot_mj.config import load_config
    from amot_mj.errors import ConfigError

    with pytest.raises(ConfigError, match=says):
        load_config("n4m5", occluders=occluders)


def test_smaller_an_ignored_runs_dir_in_a_sweep_file_is_refused(tmp_path):
    from amot_mj.errors import ConfigError
    from amot_mj.sweep import load_sweep

    f = tmp_path / "s.yaml"
    f.write_text(Path(SMOKE).read_text() + "runs_dir: /\n")
    with pytest.raises(ConfigError, match="runs_dir"):
        load_sweep(f)


def test_smaller_a_dotdot_in_a_file_uri_is_refused(tmp_path):
    res = amot("sweep", SMOKE, "--storage", "file:///tmp/a/../b", "--no-train", "--no-report",
               "--results", tmp_path / "res", cwd=tmp_path)
    one_line_refusal(res, "'..'")


@pytest.mark.parametrize("args, says", [
    (["train-coordinator", "--executors", "{tmp}/none"], "no executor models"),
    (["train-marl", "--runs-dir", "{tmp}/runs", "--run-name", "done"], "exists"),
])
def test_refusal_time_a_training_refuses_before_importing_torch(tmp_path, args, says):
    (tmp_path / "runs" / "done").mkdir(parents=True)
    (tmp_path / "runs" / "done" / "config.json").write_text("{}")
    args = [a.replace("{tmp}", str(tmp_path)) for a in args]
    code = ("import sys\nfrom amot_mj.commands import main\nrc = main(sys.argv[1:])\n"
            "print(rc, 'torch' in sys.modules)")
    res = subprocess.run([sys.executable, "-c", code, *args, "--total-steps", "64"],
                         capture_output=True, text=True, timeout=300, env=env(), cwd=tmp_path)
    assert says in res.stderr and res.stdout.split()[-2:] == ["2", "False"], \
        res.stdout[-500:] + res.stderr[-1500:]


LONG = "a" * 300


@pytest.mark.parametrize("args, says", [
    (["evaluate", "--methods", "greedy", "--out", f"{{tmp}}/{LONG}/x.json"], "--out"),
    (["evaluate", "--methods", "greedy", "--rerun", f"{LONG}.rrd"], "--rerun"),
    (["evaluate", "--methods", "mappo", "--episodes", "1", "--path", f"{{tmp}}/{LONG}"],
     "--path"),
    (["record", "--out", f"{{tmp}}/{LONG}.npz"], "--out"),
    (["replay", f"{{tmp}}/{LONG}.npz"], "recording"),
    (["train-marl", "--runs-dir", f"{{tmp}}/{LONG}"], "--runs-dir"),
    (["sweep", SMOKE, "--no-train", "--no-report", "--results", f"{{tmp}}/{LONG}"],
     "--results"),
    (["sweep", SMOKE, "--no-train", "--no-report", "--storage", f"{{tmp}}/{LONG}"],
     "--storage"),
    (["evaluate", "--methods", "greedy", "--out", "b" * 100_000], "--out"),
])
def test_enametoolong_a_path_with_an_overlong_name_is_refused_in_one_line(tmp_path, args, says):
    """A name over 255 bytes (or a path over 4096) is refused before it is used, naming the
    argument and the limit, and without echoing the whole name."""
    res = amot(*[a.replace("{tmp}", str(tmp_path)) for a in args], cwd=tmp_path)
    one_line_refusal(res, says)
    assert "Traceback" not in res.stderr and "more than the" in res.stderr
    assert len(res.stderr) < 600, len(res.stderr)


@pytest.mark.parametrize("name, says", [
    ("ENAMETOOLONG", "shorter path"), ("EROFS", "Read-only"), ("ELOOP", "symbolic links"),
    ("EACCES", "Permission denied"), ("ENOTDIR", "Not a directory"),
])
def test_enametoolong_run_main_turns_os_errors_on_a_path_into_one_short_line(capsys, name, says):
    """The last resort: an OS error about a path that no check caught ends in one line naming
    the path cut short, and exit status 2."""
    import errno

    from amot_mj.cli import run_main

    code = getattr(errno, name)

    def main(argv):
        raise OSError(code, os.strerror(code), "/tmp/" + "a" * 100_000)

    assert run_main(main, []) == 2
    err = capsys.readouterr().err
    assert err.startswith("error: ") and err.count("\n") == 1 and says in err, err[:500]
    assert len(err) < 400, len(err)


def test_json_depth_a_deep_config_json_beside_an_hrl_policy_is_no_traceback(tmp_path):
    """The reproducer: a policy folder whose own record names no seed, under a folder whose
    ``config.json`` is nested 100,000 deep. The record is read with the JSON limits: it names no
    training seed, and the evaluation runs (it was a RecursionError traceback)."""
    policy = tmp_path / "x"
    shutil.copytree(ROOT / "assets" / "policies" / "hrl" / "n4m5", policy)
    meta = json.loads((policy / "config.json").read_text())
    meta.pop("seed", None)
    meta["executors"] = str((ROOT / "assets" / "policies" / "hrl" / "n4m5" / meta["executors"])
                            .resolve())
    (policy / "config.json").write_text(json.dumps(meta))
    (tmp_path / "config.json").write_text("[" * 100_000)
    res = amot("evaluate", "--methods", "hrl", "--episodes", "1", "--no-progress", "--path",
               policy, timeout=300, cwd=tmp_path)
    assert res.returncode == 0 and "Traceback" not in res.stderr, res.stderr[-2000:]
    assert "hrl n4m5: VDM2C" in res.stdout and str(policy) in res.stdout, res.stdout[-1000:]


def test_json_depth_every_json_reader_applies_the_limits(tmp_path):
    """A store object and a lock record nested 60,000 deep are refused by the checked parser
    (a RecursionError before), and no module parses JSON around it."""
    import re

    from amot_mj.errors import FileFormatError
    from amot_mj.storage import RunStore

    store = RunStore(tmp_path / "store")
    store.write_bytes("x/summary.json", b"[" * 60_000)
    with pytest.raises(FileFormatError, match="nested 60000 deep"):
        store.read_json("x/summary.json", "run summary")
    bypass = [f"{p.relative_to(ROOT)}:{i}" for p in sorted((ROOT / "amot_mj").rglob("*.py"))
              if p.name != "io.py" for i, line in enumerate(p.read_text().splitlines(), 1)
              if re.search(r"json\.loads?\((?!json\.dumps)", line)
              and p.name != "extras.py"]  # pip's direct_url.json, below amot_mj.io's floor
    assert not bypass, bypass


def test_json_depth_a_corrupt_lock_is_taken_over_when_free_and_named_when_held(tmp_path,
                                                                               capfd):
    """A ``.lock`` whose record is torn ('[' * 60000): free (no process holds its flock), the
    next run takes it over and says so; held, a training is refused naming the file."""
    import fcntl

    from amot_mj.locks import hold_run, lock_holder

    run = tmp_path / "runs" / "x"
    run.mkdir(parents=True)
    (run / ".lock").write_text("[" * 60_000)
    with hold_run(run):
        assert lock_holder(run)["pid"] == os.getpid()
    err = capfd.readouterr().err
    assert "taking over the lock" in err and "nested 60000 deep" in err, err
    (run / ".lock").write_text("[" * 60_000)
    fd = os.open(run / ".lock", os.O_RDWR)
    try:
        fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        res = amot("train-marl", "--runs-dir", tmp_path / "runs", "--run-name", "x",
                   "--total-steps", "64", "--n-envs", "1", "--no-progress", timeout=300,
                   cwd=tmp_path)
    finally:
        os.close(fd)
    one_line_refusal(res, f"its lock {run / '.lock'} is held by an unknown holder")
    assert "Traceback" not in res.stderr and "fuser" in res.stderr


def test_json_depth_a_corrupt_lease_is_taken_over_and_said(tmp_path):
    """A storage's lease whose record is torn is no live holder's (a storage writes an object
    whole): it is taken over with one line naming it, as a stale lease is."""
    from amot_mj.storage import RunStore
    from amot_mj.storage.lease import Lease

    store, notes = RunStore(tmp_path / "store"), []
    store.write_bytes("x/.lease.json", b"[" * 60_000)
    lease = Lease(store, "x/.lease.json", "run folder x", log=notes.append)
    lease.acquire()
    assert store.read_json("x/.lease.json", "lease")["token"] == lease.token
    assert len(notes) == 1 and "taking over the lease" in notes[0] and "60000 deep" in notes[0]
    (tmp_path / "st").mkdir()
    (tmp_path / "st" / ".driver-lease.json").write_text("[" * 60_000)  # a sweep driver's
    res = amot("sweep", SMOKE, "--storage", tmp_path / "st", "--no-train", "--no-report",
               "--results", tmp_path / "res", cwd=tmp_path)
    assert res.returncode == 0 and "Traceback" not in res.stderr, res.stderr[-2000:]
    assert "taking over the lease" in res.stderr and "60000 deep" in res.stderr, res.stderr


@pytest.mark.parametrize("args, says", [
    ("eval_every: 7, eval_episodes: 3",
     r"methods\.mappo\.args\.eval_every = 7 and validation\.every = 200 .* keep validation\.every"),
    ("eval_episodes: 3",
     r"methods\.mappo\.args\.eval_episodes = 3 and validation\.episodes = 1 .* keep "
     r"validation\.episodes"),
])
def test_validation_override_a_methods_eval_args_beside_a_validation_block_are_refused(
        tmp_path, args, says):
    """With ``validation: {every: 200, episodes: 1}``, mappo's ``args: {eval_every: 7,
    eval_episodes: 3}`` were accepted and the plan used 7 and 3: now refused, naming both."""
    from amot_mj.errors import ConfigError
    from amot_mj.sweep import load_sweep

    old = "args: {n_envs: 2, hidden: 8, checkpoint_every: 200}\n"
    text = Path(SMOKE).read_text()
    assert text.count(old) == 1 and "validation: {every: 200, episodes: 1}" in text
    f = tmp_path / "s.yaml"
    f.write_text(text.replace(old, old.replace("200}", f"200, {args}}}")))
    with pytest.raises(ConfigError, match=says):
        load_sweep(f)

@pytest.mark.parametrize("call, names", [
    ("CoordinatorEnv('n4m5', executor=5)", ["executor", "int", "ExecutorPolicy"]),
    ("CoordinatorEnv('n4m5', executor=object())", ["executor", "object", ".act() and .reset()"]),
    ("CoordinatorEnv('n4m5', features=5)", ["features", "int", "'state' or 'entity'"]),
    ("ExecutorEnv('n4m5', k='x')", ["k", "str", "1..16"]),
    ("ExecutorEnv('n4m5', k=2.0)", ["k", "float", "1..16"]),
    ("MultiCameraEnv('n4m5', render_mode=3)", ["render_mode", "int", "'rgb_array'"]),
])
def test_11_a_wrong_typed_env_argument_names_its_type(call, names):
    """An env constructor given the wrong type names the argument, the type given and the type
    taken (a UsageError, and a TypeError as Python's own would be)."""
    from amot_mj.envs import CoordinatorEnv, ExecutorEnv, MultiCameraEnv  # noqa: F401 - the call
    from amot_mj.errors import UsageError

    with pytest.raises(UsageError) as err:
        eval(call)  # noqa: S307 - the calls above
    assert isinstance(err.value, TypeError)
    for word in names:
        assert word in str(err.value), (word, str(err.value))


def test_11_an_unknown_env_keyword_is_pythons_own_type_error():
    """The env constructors take no ``**kwargs``: an unknown keyword is Python's TypeError
    naming it, which says all there is to say."""
    from amot_mj.envs import CoordinatorEnv, ExecutorEnv, MultiCameraEnv

    for cls in (ExecutorEnv, CoordinatorEnv, MultiCameraEnv):
        with pytest.raises(TypeError, match="bogus"):
            cls("n4m5", bogus=1)


def _envs():
    from amot_mj.envs import CoordinatorEnv, ExecutorEnv, MultiCameraEnv

    return {"ExecutorEnv": ExecutorEnv("n4m5"), "CoordinatorEnv": CoordinatorEnv("n4m5"),
            "MultiCameraEnv": MultiCameraEnv("n4m5")}


@pytest.mark.parametrize("seed, says", [("x", "got str 'x'"), (1.5, "got float"),
                                        (True, "got bool"), ([1], "got list"),
                                        (-1, "negative")])
def test_12_a_wrong_seed_to_reset_is_a_usage_error(seed, says):
    """``reset(seed=...)`` of every env (Gymnasium's two and the PettingZoo one) names the
    seed, the type given and "int or None", instead of Gymnasium's own error."""
    import numpy as np

    from amot_mj.errors import UsageError

    for name, e in _envs().items():
        with pytest.raises(UsageError, match="seed") as err:
            e.reset(seed=seed)
        assert says in str(err.value) and name in str(err.value), str(err.value)
        if seed != -1:
            assert "int or None" in str(err.value)
        e.reset(seed=np.int64(3))  # NumPy's integers are seeds too


@pytest.mark.parametrize("action", [None, "4", {"a": 1}, object()])
def test_12_a_wrong_typed_action_to_step_is_a_usage_error(action):
    """``step`` of every env given something that is no action at all names the action, the
    type given and the action space, and moves nothing."""
    from amot_mj.errors import UsageError

    spaces = {"ExecutorEnv": "Discrete(9)", "CoordinatorEnv": "MultiBinary(20)",
              "MultiCameraEnv": "Discrete(9)"}
    for name, e in _envs().items():
        e.reset(seed=0)
        given, bad = action, action
        if name == "MultiCameraEnv" and isinstance(action, dict):  # a dict whose action is None
            given, bad = {"cam0": None, "cam1": 4, "cam2": 4, "cam3": 4}, None
        t = e.sim.t
        with pytest.raises(UsageError, match="action") as err:
            e.step(given)
        assert isinstance(err.value, TypeError)
        msg = str(err.value)
        assert f"got {type(bad).__name__}" in msg and spaces[name] in msg, msg
        assert e.sim.t == t
    with pytest.raises(UsageError, match=r"MultiDiscrete\(\[9\] \* 4\)"):
        e.step_array(None)
