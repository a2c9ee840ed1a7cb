"""Leases in a storage: the lock of a run folder (or of a whole storage, for a sweep's driver)
where no node shares a filesystem.

A lease is a small JSON file in the store (``<run>/.lease.json``, ``.driver-lease.json`` at the
root) naming its holder (host, pid, start time, command), a token of its own and the time of its
last beat. Its holder renews it (`Lease.renew`: a `amot_mj.storage.Mirror`'s upload tick, or a
thread, `Lease.held`) and removes it at the end. A lease whose last beat is older than its
timeout, or whose holder is a process of this host that no longer runs, is stale and taken over
(one line says so); a live one refuses a second holder (`amot_mj.locks.RunLockedError`, naming
the holder). A storage offers no atomic compare-and-swap, so two holders starting in the same
instant are told apart by reading the lease back after writing it: the one whose token is not
there is refused.
"""

from __future__ import annotations

import contextlib
import json
import socket
import sys
import threading
import time
import uuid

from amot_mj.io import MAX_JSON_BYTES, parse_record
from amot_mj.locks import RunLockedError, describe_holder, holder_record, pid_alive

__all__ = ["DRIVER_LEASE", "LEASE", "LEASE_TIMEOUT", "Lease"]

LEASE = ".lease.json"  # in a run folder of a storage
DRIVER_LEASE = ".driver-lease.json"  # at a storage's root: its sweep driver
LEASE_TIMEOUT = 300.0  # seconds without a beat before a lease is stale


def _note(line: str) -> None:
    print(line, file=sys.stderr, flush=True)


class Lease:
    """The lease ``rel`` in ``store`` (a `amot_mj.storage.RunStore`) for ``what`` (the words
    that name the locked thing in messages). ``group``: holders of one group (the attempts of a
    training under one sweep driver) take a live lease of that group over instead of being
    refused; '' is a group of its own."""

    def __init__(self, store, rel: str, what: str, timeout: float = LEASE_TIMEOUT,
                 group: str = "", command: str | None = None, log=_note):
        self.store, self.rel, self.what = store, rel, what
        self.timeout, self.group, self.log = float(timeout), group, log
        self.token = uuid.uuid4().hex
        self.record = {**holder_record(command), "token": self.token, "group": group,
                       "timeout_s": self.timeout}
        self.held = False

    def read(self) -> dict | None:
        """The stored lease (None: none, or unreadable)."""
        return self._read()[0]

    def _read(self) -> tuple[dict | None, str | None]:
        """The stored lease (None: none, or unreadable) and why it cannot be read (None: it was
        read, or there is none)."""
        try:
            data = self.store.read_bytes(self.rel, MAX_JSON_BYTES)
        except FileNotFoundError:
            return None, None
        return parse_record(data, "its record")

    def _stale(self, rec: dict) -> str | None:
        """Why ``rec`` no longer holds (None: it is live)."""
        beat = rec.get("beat_unix")
        timeout = rec.get("timeout_s", self.timeout)
        if not isinstance(beat, (int, float)) or not isinstance(timeout, (int, float)):
            return "whose record is incomplete"
        if rec.get("host") == socket.gethostname() and not pid_alive(rec.get("pid")):
            return "which is no longer running"
        age = time.time() - beat
        if age > timeout:
            return f"whose last beat was {age:.0f} s ago (timeout {timeout:.0f} s)"
        return None

    def _refusal(self, rec: dict) -> RunLockedError:
        age = time.time() - rec.get("beat_unix", time.time())
        return RunLockedError(
            f"{self.what} is in use: its lease {self.store.url(self.rel)} is held by "
            f"{describe_holder(rec)}, last beat {age:.0f} s ago. Wait for it to end, or stop it "
            f"(kill {rec.get('pid', '<pid>')} on {rec.get('host', 'its host')}); a lease without "
            f"a beat for {rec.get('timeout_s', self.timeout):.0f} s is taken over by the next "
            "run")

    def _write(self) -> None:
        now = time.time()
        self.record.update(beat_unix=now,
                           beat=time.strftime("%Y-%m-%d %H:%M:%S %z", time.localtime(now)))
        self.store.write_bytes(self.rel, json.dumps(self.record, sort_keys=True).encode())

    def acquire(self) -> None:
        """Take the lease, or raise `RunLockedError` naming its live holder. A lease whose record
        cannot be read (a storage writes each object whole, so no live holder left it so) is
        taken over, with one line that says so."""
        rec, unreadable = self._read()
        if unreadable:
            self.log(f"note: {self.what}: taking over the lease {self.store.url(self.rel)}, "
                     f"whose holder is unknown: {unreadable}")
        if rec and rec.get("token") != self.token:
            why = self._stale(rec)
            if why is None and not (self.group and rec.get("group") == self.group):
                raise self._refusal(rec)
            self.log(f"note: {self.what}: taking over the lease of {describe_holder(rec)}, "
                     + (why or "an earlier attempt of the same sweep"))
        self._write()
        now = self.read()
        if not now or now.get("token") != self.token:  # another holder wrote in the same instant
            raise self._refusal(now or {})
        self.held = True

    def renew(self) -> None:
        """Beat: write the lease again with the time now; `RunLockedError` if another holder
        took it over meanwhile."""
        rec = self.read()
        if rec and rec.get("token") != self.token:
            self.held = False
            raise RunLockedError(f"{self.what}: its lease {self.store.url(self.rel)} was taken "
                                 f"over by {describe_holder(rec)}")
        self._write()

    def release(self) -> None:
        """Remove the lease where it is still this holder's."""
        if not self.held:
            return
        self.held = False
        rec = self.read()
        if rec and rec.get("token") == self.token:
            self.store.delete(self.rel)

    @contextlib.contextmanager
    def holding(self, every: float | None = None):
        """Hold the lease for the ``with`` block, beating every ``every`` seconds (default: a
        quarter of the timeout) from a thread."""
        self.acquire()
        stop = threading.Event()

        def beat():
            while not stop.wait(every or self.timeout / 4):
                with contextlib.suppress(Exception):  # a missed beat: the next one tries again
                    self.renew()

        t = threading.Thread(target=beat, daemon=True, name=f"lease {self.rel}")
        t.start()
        try:
            yield self
        finally:
            stop.set()
            t.join(timeout=5.0)
            self.release()
