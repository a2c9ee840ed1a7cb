"""One writer per run folder: an exclusive lock on ``<run>/.lock``.

A training, a resume or a sweep's job holds the lock for as long as it writes its run folder
(`hold_run`; the trainers take it before they write ``config.json``, the scripts keep it until
``summary.json`` is written). It is an OS advisory lock (``flock``) on an open file, so the
kernel drops it when its process dies, however it dies; the file holds a small JSON record of
the holder (host, pid, start time, command) for the message that refuses a second writer
(`RunLockedError`). A record left by a holder that died (the file is removed when a holder
ends normally) is taken over, with one line on stderr that says so.

The lock is re-entrant in the thread that holds it (a script holds it around the trainer, which
holds it too) and released when the outermost holder ends, normally or by an exception, so a
later ``--resume`` in the same process finds the folder free.
"""

from __future__ import annotations

import contextlib
import errno
import fcntl
import functools
import inspect
import json
import os
import shlex
import socket
import sys
import threading
import time
from pathlib import Path

from amot_mj.errors import AmotError
from amot_mj.io import parse_record

__all__ = ["LOCK_FILE", "RunLockedError", "describe_holder", "holder_record", "hold_run",
           "holds_run", "keep", "keep_locked", "lock_holder", "lock_scope", "pid_alive"]

LOCK_FILE = ".lock"
_UNSUPPORTED = (errno.ENOLCK, errno.EOPNOTSUPP, errno.ENOSYS, errno.EINVAL)


class RunLockedError(AmotError, RuntimeError):
    """Another process (or another thread of this one) writes the run folder."""


_HELD: dict[Path, list] = {}  # resolved run folder -> [fd, thread id, depth, created the folder]
_GUARD = threading.Lock()
_SCOPES = threading.local()  # .stack: the ExitStacks of the `lock_scope` calls running here


def _command_line() -> str:
    """This process's command line (``sys.argv[0]`` as the script set it, then its arguments)."""
    return " ".join([sys.argv[0], shlex.join(sys.argv[1:])]).strip() if sys.argv else ""


def holder_record(command: str | None = None) -> dict:
    """Who holds a lock: this host, process, the time now and the command line."""
    now = time.time()
    return {"host": socket.gethostname(), "pid": os.getpid(), "started_unix": now,
            "started": time.strftime("%Y-%m-%d %H:%M:%S %z", time.localtime(now)),
            "command": command if command is not None else _command_line()}


def describe_holder(rec: dict | None) -> str:
    """``host H pid P (started S, command: C)`` for a holder record (or that it is unknown)."""
    if not rec:
        return "an unknown holder (its record is empty or unreadable)"
    text = f"{rec.get('host', '?')} pid {rec.get('pid', '?')} (started {rec.get('started', '?')}"
    return text + (f", command: {rec['command']})" if rec.get("command") else ")")


def pid_alive(pid) -> bool:
    """Whether process ``pid`` runs on this host (True where that cannot be told)."""
    if not isinstance(pid, int) or isinstance(pid, bool) or not 0 < pid < 2 ** 31:
        return False  # no process has such a pid (os.kill takes a C int)
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:
        return True
    return True


def _read(fd: int) -> dict | None:
    return _record(fd)[0]


def _record(fd: int) -> tuple[dict | None, str | None]:
    """The holder record in the lock file open at ``fd`` (None: empty or unreadable), and why
    it cannot be read (None: it was read, or the file is empty)."""
    try:
        data = os.pread(fd, 1 << 16, 0)
    except OSError as err:
        return None, f"its holder record cannot be read ({err.strerror or err})"
    if not data.strip():
        return None, None
    return parse_record(data, "its holder record")


def _write(fd: int, rec: dict) -> None:
    data = json.dumps(rec, sort_keys=True).encode() + b"\n"
    os.ftruncate(fd, 0)
    os.pwrite(fd, data, 0)
    os.fsync(fd)


def lock_holder(run_dir: Path) -> dict | None:
    """The record in ``<run_dir>/.lock`` (the holder, or a dead one's leftover), or None."""
    try:
        fd = os.open(Path(run_dir) / LOCK_FILE, os.O_RDONLY | os.O_CLOEXEC)
    except OSError:
        return None
    try:
        return _read(fd)
    finally:
        os.close(fd)


def _refusal(run_dir: Path, rec: dict | None) -> RunLockedError:
    lock = Path(run_dir) / LOCK_FILE
    stop = (f"kill {rec.get('pid', '<pid>')} on {rec.get('host', 'its host')}" if rec else
            f"the process that `fuser {lock}` names")
    return RunLockedError(
        f"run folder {run_dir} is in use: its lock {lock} is held by "
        f"{describe_holder(rec)}. Wait for that training to end, or stop it ({stop}), then "
        "continue the run with --resume; a lock whose holder died is taken over by the next run")


def _same_file(fd: int, path: Path) -> bool:
    try:
        a, b = os.fstat(fd), os.stat(path)
    except OSError:
        return False
    return (a.st_dev, a.st_ino) == (b.st_dev, b.st_ino)


def _take(run_dir: Path, key: Path, command: str | None, log) -> int:
    """Open and lock ``<key>/.lock``: its descriptor, with this process's record written."""
    path = key / LOCK_FILE
    me = (socket.gethostname(), os.getpid())
    for _ in range(100):
        fd = os.open(path, os.O_RDWR | os.O_CREAT | os.O_CLOEXEC, 0o644)
        try:
            try:
                fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
                locked = True
            except BlockingIOError:
                rec, torn = _record(fd)
                for _ in range(20):  # the holder is between its lock and its record
                    if rec or torn:  # a torn record stays torn: no wait for it
                        break
                    time.sleep(0.01)
                    rec, torn = _record(fd)
                raise _refusal(run_dir, rec) from None
            except OSError as err:
                if err.errno not in _UNSUPPORTED:
                    raise
                locked = False  # a filesystem without flock: the record alone decides
            if locked and not _same_file(fd, path):
                os.close(fd)  # its holder removed it as it ended: lock the file there now
                continue
            rec, unreadable = _record(fd)
            if locked and unreadable:  # no process holds it: a dead holder's torn record
                log(f"note: {run_dir}: taking over the lock {path}, which no process holds; "
                    f"{unreadable}")
            if rec and (rec.get("host"), rec.get("pid")) != me:
                here = rec.get("host") == me[0]
                if not locked and (not here or pid_alive(rec.get("pid"))):
                    raise _refusal(run_dir, rec)
                gone = "is no longer running" if not here or not pid_alive(rec.get("pid")) \
                    else "holds no lock on it"
                log(f"note: {run_dir}: taking over the lock of {describe_holder(rec)}, which "
                    f"{gone}")
            _write(fd, holder_record(command))
            return fd
        except BaseException:
            os.close(fd)
            raise
    raise RunLockedError(f"run folder {run_dir}: its lock file {path} keeps being replaced; "
                         "another process is starting and ending runs there, try again")


def _note(line: str) -> None:
    print(line, file=sys.stderr, flush=True)


def acquire(run_dir: Path, command: str | None = None, log=_note) -> None:
    """Take the lock of ``run_dir`` (created if missing) or raise `RunLockedError`; re-entrant
    in the thread that holds it. ``command``: what the record names (default: ``sys.argv``)."""
    key = Path(run_dir).resolve()
    with _GUARD:
        held = _HELD.get(key)
        if held is not None:
            if held[1] != threading.get_ident():
                raise RunLockedError(f"run folder {run_dir} is in use by another thread of this "
                                     f"process ({describe_holder(_read(held[0]))}); wait for "
                                     "its training to end")
            held[2] += 1
            return
        created = not key.exists()
        key.mkdir(parents=True, exist_ok=True)
        try:
            fd = _take(Path(run_dir), key, command, log)
        except BaseException:
            if created:
                with contextlib.suppress(OSError):
                    key.rmdir()
            raise
        _HELD[key] = [fd, threading.get_ident(), 1, created]


def release(run_dir: Path) -> None:
    """Undo one `acquire`; the outermost removes the lock file, then unlocks it (and removes
    the folder where the lock created it and nothing else was written there)."""
    key = Path(run_dir).resolve()
    with _GUARD:
        held = _HELD.get(key)
        if held is None:
            return
        held[2] -= 1
        if held[2] > 0:
            return
        del _HELD[key]
        fd, created = held[0], held[3]
        try:
            with contextlib.suppress(OSError):
                if _same_file(fd, key / LOCK_FILE):
                    os.unlink(key / LOCK_FILE)
            with contextlib.suppress(OSError):
                fcntl.flock(fd, fcntl.LOCK_UN)  # also for worker processes that share it
        finally:
            os.close(fd)
        if created:
            with contextlib.suppress(OSError):
                key.rmdir()  # only where it is empty


@contextlib.contextmanager
def hold_run(run_dir: Path, command: str | None = None):
    """Hold the lock of ``run_dir`` for the ``with`` block (see the module text)."""
    acquire(run_dir, command)
    try:
        yield
    finally:
        release(run_dir)


def holds_run(fn):
    """Decorate a trainer whose ``run_dir`` argument names its run folder: it runs holding that
    folder's lock (`hold_run`)."""
    sig = inspect.signature(fn)

    @functools.wraps(fn)
    def wrapper(*args, **kwargs):
        with hold_run(sig.bind_partial(*args, **kwargs).arguments["run_dir"]):
            return fn(*args, **kwargs)

    return wrapper


def lock_scope(fn):
    """Decorate a script's ``main``: the locks it takes with `keep_locked` are held until it
    returns or raises (so a run folder stays locked until its ``summary.json`` is written)."""
    @functools.wraps(fn)
    def wrapper(*args, **kwargs):
        scopes = _SCOPES.__dict__.setdefault("stack", [])
        with contextlib.ExitStack() as stack:
            scopes.append(stack)
            try:
                return fn(*args, **kwargs)
            finally:
                scopes.pop()

    return wrapper


def keep(cm):
    """Enter the context manager ``cm`` (a lock, a lease) until the innermost `lock_scope`
    ends; returns what it yields."""
    scopes = getattr(_SCOPES, "stack", None)
    if not scopes:
        raise RuntimeError("keep runs inside a function decorated with lock_scope")
    return scopes[-1].enter_context(cm)


def keep_locked(run_dir: Path) -> None:
    """Take the lock of ``run_dir`` (`hold_run`) until the innermost `lock_scope` ends."""
    keep(hold_run(run_dir))
