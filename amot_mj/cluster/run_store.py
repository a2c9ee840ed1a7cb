"""Where a sweep's run folders live, and how its tasks reach them (`Runs`): a local folder
written in place, or a storage URI that each task uploads to."""

from __future__ import annotations

import contextlib
import dataclasses
import math
import os
from dataclasses import dataclass
from pathlib import Path

from amot_mj.errors import UsageError

PROBE_TIMEOUT = 3.0  # seconds a remote storage has to open, answer and take a probe file


@dataclass
class Runs:
    """Where a sweep's run folders live, and how its tasks reach them.

    ``storage`` None: the local folder ``local`` (absolute), written in place. Otherwise the
    canonical storage URI; ``scratch`` is each node's scratch root (default: its temp folder),
    ``upload_every`` the seconds between a training's uploads; ``driver`` the token of the
    sweep driver's lease on the storage (`driver_lease`), which its trainings' leases name."""

    local: Path | None = None
    storage: str | None = None
    scratch: str | None = None
    upload_every: float = 30.0
    driver: str = ""

    @classmethod
    def at(cls, runs=None, storage=None, scratch=None, upload_every: float = 30.0,
           cwd=None) -> Runs:
        """From the command line's ``--runs`` / ``--storage``: relative paths are made absolute
        against ``cwd`` (default: this process's), so every task means the same folder."""
        from amot_mj.storage import canonical

        if runs is not None and storage is not None:
            raise UsageError("give --runs (a folder every node sees) or --storage (a folder or "
                             "URI that tasks upload to), not both")
        if scratch is not None and storage is None:
            raise UsageError("--scratch is where trainings work before they upload to "
                             "--storage; give --storage too")
        if not (isinstance(upload_every, (int, float)) and math.isfinite(upload_every)
                and upload_every > 0):
            raise UsageError(f"--upload-every {upload_every} must be a finite number of seconds "
                             "> 0")
        base = Path(cwd or os.getcwd())
        if storage is not None:
            if scratch is not None:  # the same path on every node, as the driver means it
                scratch = str(Path(scratch).expanduser() if Path(scratch).expanduser()
                              .is_absolute() else base / scratch)
            return cls(storage=canonical(storage, base), scratch=scratch,
                       upload_every=float(upload_every))
        local = Path(runs or "runs").expanduser()
        return cls(local=(local if local.is_absolute() else base / local).resolve())

    @classmethod
    def coerce(cls, runs) -> Runs:
        """A `Runs`, or a local folder (str or Path) as one."""
        return runs if isinstance(runs, Runs) else cls.at(runs=runs)

    @property
    def direct(self) -> bool:
        """Run folders in a local folder, written in place (no storage URI)."""
        return self.storage is None

    def store(self):
        """The `amot_mj.storage.RunStore` of these run folders (a local one for ``--runs``)."""
        from amot_mj.storage import RunStore

        return RunStore(self.storage if self.storage else self.local)

    def plan_root(self) -> Path:
        """The ``runs_dir`` to plan jobs with: the local folder, or '.' (paths relative to the
        storage root, and to a task's scratch folder)."""
        return self.local if self.direct else Path(".")

    def rel(self, path) -> str:
        """A planned run folder as a path relative to the storage root."""
        path = Path(path)
        if self.direct and path.is_absolute():
            path = path.relative_to(self.local)
        return path.as_posix()

    def where(self, path) -> str:
        """A planned run folder as the user finds it (for messages)."""
        return str(path) if self.direct else self.store().url(self.rel(path))


@contextlib.contextmanager
def driver_lease(runs: Runs):
    """Hold the lease of the one sweep driver of a storage (``.driver-lease.json`` at its
    root, `amot_mj.storage.lease.Lease`) for the ``with`` block; yields ``runs`` with its token
    as ``driver``. A second driver on the same storage is refused, naming the first. Run folders
    written in place (no storage) are locked one by one by their trainings instead."""
    if runs.direct:
        yield runs
        return
    from amot_mj.storage.lease import DRIVER_LEASE, LEASE_TIMEOUT, Lease

    store = runs.store()
    lease = Lease(store, DRIVER_LEASE, f"storage {store.uri} (its sweep driver)",
                  max(LEASE_TIMEOUT, 4 * runs.upload_every))
    with lease.holding(every=min(runs.upload_every, lease.timeout / 4)):
        yield dataclasses.replace(runs, driver=lease.token)


def check_runs_place(runs: Runs, timeout: float = PROBE_TIMEOUT) -> None:
    """Before any work (and before Ray starts): the place of the run folders takes a new file.
    A local folder (``--runs``, a path or a ``file://`` storage) is tried with a temporary file;
    a remote storage must open, answer and take (then lose) a small probe file within
    ``timeout`` seconds, since a store without network or credentials can otherwise wait for
    minutes. UsageError naming the place and the fix."""
    from amot_mj.cli import check_writable

    if runs.direct:
        check_writable("--runs", runs.local)
        return
    if runs.storage.startswith("file://"):
        path = Path(runs.storage[len("file://"):])
        if path.exists() and not path.is_dir():
            raise UsageError(f"--storage {runs.storage} is a file; give a folder (or a URI) for "
                             "the run folders")
        check_writable("--storage", path)
        return
    _probe_remote(runs.storage, timeout)


# The probe of a remote storage, run in a child process: a filesystem call that waits on a
# network never returns to be stopped, and an object store's exit hooks wait for it too.
_PROBE = """import sys, uuid
try:
    from amot_mj.storage import RunStore
    store = RunStore(sys.argv[1])
    rel = ".amot-mj-write-test-" + uuid.uuid4().hex
    store.write_bytes(rel, b"")
    store.delete(rel)
except Exception as err:
    from amot_mj.cli import one_line
    print(("usage: " if type(err).__name__ == "UsageError" else "other: ") + one_line(err, 300))
    sys.exit(3)
"""


def _probe_remote(uri: str, timeout: float) -> None:
    """Open the storage ``uri``, write a probe file at its root and delete it, in a child process
    stopped after ``timeout`` seconds; UsageError naming the URI and the fix where it fails."""
    import subprocess
    import sys

    env = {**os.environ, "PYTHONPATH": os.pathsep.join(p for p in sys.path if p),
           "AWS_EC2_METADATA_DISABLED": os.environ.get("AWS_EC2_METADATA_DISABLED", "true")}
    try:
        res = subprocess.run([sys.executable, "-c", _PROBE, uri], capture_output=True, text=True,
                             timeout=timeout, env=env, stdin=subprocess.DEVNULL)
    except subprocess.TimeoutExpired:
        raise UsageError(f"--storage {uri}: no answer in {timeout:.1f} s; check the URI, the "
                         "network and the credentials (nothing was started)") from None
    if res.returncode == 0:
        return
    line = (res.stdout.strip().splitlines() or [""])[-1]
    if line.startswith("usage: "):
        raise UsageError(line[len("usage: "):])
    why = line[len("other: "):] if line.startswith("other: ") else \
        " ".join(res.stderr.split())[-300:] or f"exit status {res.returncode}"
    raise UsageError(f"--storage {uri}: cannot write there ({why}); check the bucket, the "
                     "credentials and the network")
