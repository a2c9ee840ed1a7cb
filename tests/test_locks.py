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
