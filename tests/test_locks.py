"""One writer per run folder: a second training of the same folder is refused at once and names
the holder; a lock whose holder died is taken over; the lock ends with its training."""

import csv
import json
import os
import signal
import socket
import subprocess
import sys
import threading
import time
from pathlib import Path

import pytest

from amot_mj import locks
from amot_mj.locks import LOCK_FILE, RunLockedError, hold_run

ROOT = Path(__file__).resolve().parents[1]
TRAIN = ["train-marl", "--total-steps", "4000", "--n-envs", "2", "--hidden", "8",
         "--checkpoint-every", "400", "--no-progress"]
HOLD = ("import sys, time; from amot_mj.locks import acquire; acquire(sys.argv[1]); "
        "print('held', flush=True); time.sleep(60)")


def amot(*args) -> list[str]:
    return [sys.executable, "-m", "amot_mj.commands", *map(str, args)]


def env() -> dict:
    return {**os.environ, "PYTHONPATH": os.pathsep.join(
        [str(ROOT), *filter(None, [os.environ.get("PYTHONPATH")])]),
        "MUJOCO_GL": os.environ.get("MUJOCO_GL", "egl")}


def rows(run: Path) -> list[tuple[str, str, str]]:
    """The episode rows of a progress.csv, less their wall times."""
    with open(run / "progress.csv", newline="") as f:
        return [(r[0], r[2], r[3]) for r in csv.reader(f)]


def summary(run: Path) -> dict:
    s = json.loads((run / "summary.json").read_text())
    return {k: v for k, v in s.items() if k not in ("wall_s", "steps_per_s")}


def holder(run: Path) -> subprocess.Popen:
    """A process that holds the lock of ``run`` until it is killed."""
    p = subprocess.Popen([sys.executable, "-c", HOLD, str(run)], stdout=subprocess.PIPE,
                         text=True, env=env())
    assert p.stdout.readline().strip() == "held"
    return p


def wait_for(path: Path, proc: subprocess.Popen, timeout: float = 120.0) -> None:
    t0 = time.time()
    while not path.is_file():
        assert proc.poll() is None, "the training ended before its first checkpoint"
        assert time.time() - t0 < timeout
        time.sleep(0.1)


@pytest.mark.slow
def test_second_training_of_a_folder_is_refused(tmp_path):
    """The reproducer: a run, and while it trains the same command with --resume. The second
    exits 2 naming the first (host, pid, start); the first's log and summary are those of the
    same run undisturbed (trained beside it)."""
    alone = subprocess.Popen(amot(*TRAIN, "--runs-dir", tmp_path, "--run-name", "alone"),
                             cwd=tmp_path, env=env(), stdout=subprocess.DEVNULL,
                             stderr=subprocess.PIPE, text=True)
    first = subprocess.Popen(amot(*TRAIN, "--runs-dir", tmp_path, "--run-name", "x"),
                             cwd=tmp_path, env=env(), stdout=subprocess.DEVNULL,
                             stderr=subprocess.PIPE, text=True)
    wait_for(tmp_path / "x" / "checkpoints" / "latest.json", first)
    second = subprocess.run(amot(*TRAIN, "--runs-dir", tmp_path, "--run-name", "x", "--resume"),
                            cwd=tmp_path, env=env(), capture_output=True, text=True, timeout=120)
    assert first.poll() is None, "the first run ended before the second asked"
    assert second.returncode == 2, second.stdout + second.stderr
    msg = second.stderr
    assert "is in use" in msg and f"pid {first.pid}" in msg and socket.gethostname() in msg
    assert "started " in msg and "--resume" in msg, msg
    assert first.wait(timeout=300) == 0, first.stderr.read()
    assert alone.wait(timeout=300) == 0, alone.stderr.read()
    assert rows(tmp_path / "x") == rows(tmp_path / "alone")
    assert summary(tmp_path / "x") == summary(tmp_path / "alone")
    assert not (tmp_path / "x" / LOCK_FILE).exists()  # removed as the run ended


def test_live_holder_refuses_then_dead_holder_is_taken_over(tmp_path, capsys):
    run = tmp_path / "run"
    p = holder(run)
    try:
        with pytest.raises(RunLockedError) as err, hold_run(run):
            pass
        msg = str(err.value)
        assert f"pid {p.pid}" in msg and socket.gethostname() in msg and "started " in msg
    finally:
        p.send_signal(signal.SIGKILL)
        p.wait()
    assert (run / LOCK_FILE).is_file()  # killed: its record stays, the kernel dropped the lock
    with hold_run(run):
        assert locks.lock_holder(run)["pid"] == os.getpid()
    note = capsys.readouterr().err
    assert f"taking over the lock of {socket.gethostname()} pid {p.pid} (started " in note
    assert "which is no longer running" in note
    assert not (run / LOCK_FILE).exists()


def test_stale_record_of_a_dead_pid_is_taken_over(tmp_path, capsys):
    dead = subprocess.Popen([sys.executable, "-c", "pass"])
    dead.wait()
    run = tmp_path / "run"
    run.mkdir()
    (run / LOCK_FILE).write_text(json.dumps({"host": socket.gethostname(), "pid": dead.pid,
                                             "started": "2020-01-01 00:00:00 +0000",
                                             "command": "amot-mj train-marl"}))
    with hold_run(run):
        pass
    note = capsys.readouterr().err
    assert (f"taking over the lock of {socket.gethostname()} pid {dead.pid} (started "
            "2020-01-01 00:00:00 +0000, command: amot-mj train-marl), which is no longer "
            "running") in note


def test_reentrant_in_its_thread_refused_in_another(tmp_path):
    run = tmp_path / "run"
    with hold_run(run), hold_run(run):
        assert (run / LOCK_FILE).is_file()
        out = {}

        def other():
            try:
                with hold_run(run):
                    pass
            except RunLockedError as err:
                out["err"] = err

        t = threading.Thread(target=other)
        t.start()
        t.join()
        assert "another thread" in str(out["err"])
    assert not run.exists()  # the lock made the folder; nothing else was written there


def test_lock_ends_with_the_training_so_resume_in_process_works(tmp_path):
    from amot_mj.commands.train_marl import main

    args = [*TRAIN[1:], "--runs-dir", str(tmp_path), "--run-name", "x"]
    args[args.index("4000")] = "800"
    main([*args, "--stop-after", "400"])
    assert not (tmp_path / "x" / LOCK_FILE).exists() and not locks._HELD
    with pytest.raises(Exception, match="other settings"):  # an error also ends the lock
        main([*args, "--resume", "--hidden", "9"])
    assert not locks._HELD
    main([*args, "--resume"])
    assert json.loads((tmp_path / "x" / "summary.json").read_text())["num_timesteps"] == 800
    assert not locks._HELD and not (tmp_path / "x" / LOCK_FILE).exists()
    p = holder(tmp_path / "x")  # while another process holds it, the trainer is refused
    try:
        with pytest.raises(RunLockedError, match=f"pid {p.pid}"):
            main([*args, "--resume"])
    finally:
        p.send_signal(signal.SIGKILL)
        p.wait()


# ---- a storage: leases ------------------------------------------------------------------------

TASK = """
import sys
from pathlib import Path
from amot_mj.cli import run_main
from amot_mj.cluster.run_store import Runs
from amot_mj.cluster.tasks import train_task

from amot_mj.cli import parse
from amot_mj.sweep.jobs import Job
from amot_mj.train.settings import MARLSettings

store, scratch, driver, *args = sys.argv[1:]
settings = parse(MARLSettings, [*args, "--runs-dir", ".", "--run-name", "x"]).check()
job = Job("x", "marl", settings, Path("x"), settings.total_steps)
runs = Runs(storage=store, scratch=scratch, upload_every=0.5, driver=driver)
def main(argv):
    out = train_task(job, runs)
    print(out["tail"])
    return out["rc"]
sys.exit(run_main(main))
"""


def store_of(path: Path):
    from amot_mj.storage import RunStore

    return RunStore(path)


def test_lease_refuses_a_live_holder_and_takes_over_a_stale_one(tmp_path):
    from amot_mj.storage.lease import Lease

    store, notes = store_of(tmp_path / "store"), []
    first = Lease(store, "x/.lease.json", "run folder x", timeout=60, group="a")
    first.acquire()
    assert store.read_json("x/.lease.json")["token"] == first.token
    with pytest.raises(RunLockedError) as err:
        Lease(store, "x/.lease.json", "run folder x", timeout=60, group="b").acquire()
    assert f"pid {os.getpid()}" in str(err.value) and socket.gethostname() in str(err.value)
    again = Lease(store, "x/.lease.json", "run folder x", group="a", log=notes.append)
    again.acquire()  # a later attempt under the same driver supersedes the earlier one
    assert "an earlier attempt of the same sweep" in notes[-1]
    with pytest.raises(RunLockedError, match="taken over"):
        first.renew()
    rec = store.read_json("x/.lease.json")
    store.write_bytes("x/.lease.json", json.dumps({**rec, "beat_unix": time.time() - 120,
                                                   "timeout_s": 60}).encode())
    late = Lease(store, "x/.lease.json", "run folder x", group="b", log=notes.append)
    late.acquire()
    assert "whose last beat was 120 s ago" in notes[-1] and f"pid {os.getpid()}" in notes[-1]
    dead = subprocess.Popen([sys.executable, "-c", "pass"])
    dead.wait()
    store.write_bytes("x/.lease.json", json.dumps({**rec, "pid": dead.pid,
                                                   "beat_unix": time.time()}).encode())
    Lease(store, "x/.lease.json", "run folder x", group="b", log=notes.append).acquire()
    assert f"pid {dead.pid}" in notes[-1] and "which is no longer running" in notes[-1]


def test_lease_is_renewed_by_the_mirror_and_removed_at_its_end(tmp_path):
    from amot_mj.storage import Mirror, Superseded

    store = store_of(tmp_path / "store")
    local = tmp_path / "scratch" / "x"
    local.mkdir(parents=True)
    m = Mirror(store, local, "x", owner_rel="logs/x.owner", token="t1", lease_group="a")
    m.claim()
    beat = store.read_json("x/.lease.json")["beat_unix"]
    time.sleep(0.05)
    m.tick()
    assert store.read_json("x/.lease.json")["beat_unix"] > beat
    other = Mirror(store, local, "x", owner_rel="logs/x.owner", token="t2", lease_group="b")
    with pytest.raises(RunLockedError, match="is in use"):
        other.claim()
    (local / "summary.json").write_text("{}")
    m.final()
    assert store.is_file("x/summary.json") and not store.is_file("x/.lease.json")
    other.claim()  # free again
    Mirror(store, local, "x", owner_rel="logs/x.owner", token="t3", lease_group="b").claim()
    with pytest.raises(Superseded):  # a later attempt under the same driver took it over
        other.tick()


def test_a_second_sweep_driver_on_a_storage_is_refused(tmp_path):
    from amot_mj.cluster.run_store import Runs, driver_lease

    runs = Runs.at(storage=tmp_path / "store")
    with driver_lease(runs) as held:
        assert held.driver and store_of(tmp_path / "store").is_file(".driver-lease.json")
        with pytest.raises(RunLockedError, match="its sweep driver") as err, \
                driver_lease(runs):
            pass
        assert f"pid {os.getpid()}" in str(err.value)
    assert not store_of(tmp_path / "store").is_file(".driver-lease.json")


@pytest.mark.slow
def test_second_training_of_a_stored_run_is_refused(tmp_path):
    """The reproducer for a storage: a sweep's training of a run, and while it trains another
    driver's training of the same run. The second exits 2 naming the first; the stored log and
    summary are those of the same run undisturbed."""
    store = f"file://{tmp_path / 'store'}"
    alone = subprocess.Popen(amot(*TRAIN, "--runs-dir", tmp_path, "--run-name", "alone"),
                             cwd=tmp_path, env=env(), stdout=subprocess.DEVNULL,
                             stderr=subprocess.PIPE, text=True)

    def task(driver):
        return [sys.executable, "-c", TASK, store, str(tmp_path / f"scratch-{driver}"), driver,
                *TRAIN[1:]]

    first = subprocess.Popen(task("a"), cwd=tmp_path, env=env(), stdout=subprocess.PIPE,
                             stderr=subprocess.STDOUT, text=True)
    wait_for(tmp_path / "store" / "x" / "checkpoints" / "latest.json", first)
    second = subprocess.run(task("b"), cwd=tmp_path, env=env(), capture_output=True, text=True,
                            timeout=120)
    assert first.poll() is None, "the first training ended before the second asked"
    assert second.returncode == 2, second.stdout + second.stderr
    msg = second.stderr
    assert "is in use" in msg and f"pid {first.pid}" in msg and socket.gethostname() in msg, msg
    assert first.wait(timeout=300) == 0, first.stdout.read()
    assert alone.wait(timeout=300) == 0, alone.stderr.read()
    assert rows(tmp_path / "store" / "x") == rows(tmp_path / "alone")
    assert summary(tmp_path / "store" / "x") == summary(tmp_path / "alone")
    assert not (tmp_path / "store" / "x" / ".lease.json").exists()
