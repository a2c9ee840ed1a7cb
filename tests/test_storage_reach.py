"""A sweep's run-folder place is tried before Ray starts: a folder that cannot be written, a path
under /proc, and object stores without credentials or network are each refused in one line, a
remote one within 5 s, and Ray is never imported."""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]

# the sweep command in a fresh interpreter: its exit status, its time, and whether Ray loaded
PROG = """import json, sys, time
from amot_mj.commands import main
t0 = time.perf_counter()
rc = main(sys.argv[1:])
print(json.dumps({"rc": rc, "s": time.perf_counter() - t0, "ray": "ray" in sys.modules}))
"""


def sweep_refusal(tmp_path, *args) -> tuple[dict, str]:
    """``amot-mj sweep sweeps/smoke.yaml ARGS`` in a child: (its record, its stderr)."""
    env = {**os.environ, "PYTHONPATH": str(ROOT), "MUJOCO_GL": "egl"}
    for key in ("AWS_ACCESS_KEY_ID", "AWS_SECRET_ACCESS_KEY", "AWS_SESSION_TOKEN", "AWS_PROFILE",
                "GOOGLE_APPLICATION_CREDENTIALS"):
        env.pop(key, None)
    env["HOME"] = str(tmp_path)  # no credentials file of this machine's user either
    res = subprocess.run([sys.executable, "-c", PROG, "sweep", str(ROOT / "sweeps" / "smoke.yaml"),
                          "--results", str(tmp_path / "results"), *map(str, args)],
                         capture_output=True, text=True, cwd=tmp_path, env=env, timeout=120)
    assert res.returncode == 0, res.stderr
    return json.loads(res.stdout.strip().splitlines()[-1]), res.stderr


def can_write(folder: Path) -> bool:
    import tempfile

    try:
        fd, name = tempfile.mkstemp(dir=folder)
    except OSError:
        return False
    os.close(fd)
    os.unlink(name)
    return True


def assert_refused(out: dict, err: str, says: str, tmp_path: Path, within: float = 5.0) -> None:
    assert out["rc"] == 2 and err.count("\n") == 1 and err.startswith("error: "), (out, err)
    assert says in err, err
    assert not out["ray"], "Ray was imported before the storage was checked"
    assert out["s"] < within, out
    assert not (tmp_path / "results").exists()


def test_a_folder_that_cannot_be_written_is_refused(tmp_path):
    ro = tmp_path / "ro"
    ro.mkdir()
    ro.chmod(0o555)
    try:
        if can_write(ro):
            pytest.skip("this user (root) writes in a read-only folder; the next test uses a "
                        "filesystem that refuses everyone")
        for flag in ("--storage", "--runs"):
            out, err = sweep_refusal(tmp_path, flag, ro)
            assert_refused(out, err, f"{flag}: cannot write in {ro}", tmp_path)
    finally:
        ro.chmod(0o755)


@pytest.mark.parametrize("flag", ["--storage", "--runs"])
def test_a_folder_no_one_may_write_is_refused(tmp_path, flag):
    where = Path("/sys/fs")
    if not where.is_dir() or can_write(where):
        pytest.skip("no /sys/fs that refuses writes on this machine")
    out, err = sweep_refusal(tmp_path, flag, where / "runs")
    assert_refused(out, err, f"{flag}: cannot write in /sys/fs", tmp_path)


@pytest.mark.parametrize("where", ["/proc/nope", "file:///proc/nope"])
def test_a_place_under_proc_is_refused(tmp_path, where):
    out, err = sweep_refusal(tmp_path, "--storage", where)
    assert_refused(out, err, "--storage: cannot write in /proc", tmp_path)


@pytest.mark.parametrize("uri", ["s3://amot-mj-no-such-bucket/runs",
                                 "gs://amot-mj-no-such-bucket/runs"])
def test_an_object_store_without_credentials_is_refused_within_5_s(tmp_path, uri):
    """Without network or credentials the store's client waits for minutes; the probe is
    stopped after a few seconds. Where no client for the scheme is installed (pyarrow's own or
    fsspec's), the refusal names that instead: either way one line, before Ray."""
    out, err = sweep_refusal(tmp_path, "--storage", uri)
    assert_refused(out, err, f"--storage {uri}", tmp_path)
    assert any(w in err for w in ("no answer in", "cannot write there", "no filesystem opens it",
                                  "credentials")), err


def test_the_library_check_takes_a_writable_place(tmp_path):
    from amot_mj.cluster.run_store import Runs, check_runs_place
    from amot_mj.errors import UsageError

    check_runs_place(Runs.at(runs=tmp_path / "new" / "runs"))  # a folder still to be made
    check_runs_place(Runs.at(storage=tmp_path))
    assert list(tmp_path.iterdir()) == []  # the probe leaves nothing behind
    (tmp_path / "afile").write_text("x")
    with pytest.raises(UsageError, match="is a file"):
        check_runs_place(Runs.at(storage=tmp_path / "afile"))
    with pytest.raises(UsageError, match="is a file, not a folder"):
        check_runs_place(Runs.at(runs=tmp_path / "afile" / "runs"))
