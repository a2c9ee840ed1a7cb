"""Moving run folders between a node's scratch folder and the storage: `fetch` before a
training or an evaluation, `Mirror` while a training runs, `localise_executors` and
`portable_config` for a coordinator's record of its executors."""

from __future__ import annotations

import json
import shutil
from pathlib import Path

from amot_mj.io import parse_json, read_json
from amot_mj.storage.lease import LEASE, LEASE_TIMEOUT, Lease
from amot_mj.storage.store import CHECKPOINTS, SKIP_FOR_EVALUATION, RunStore, relative


def localise_executors(run_dir: Path, executors: Path) -> None:
    """Point a downloaded coordinator run's ``config.json`` at the executors downloaded beside
    it, as the training script records them (an absolute path), so the run resumes and loads
    on this node."""
    f = Path(run_dir) / "config.json"
    if not f.is_file():
        return
    meta = read_json(f, "run record")
    if meta.get("kind") != "coordinator" or "executors" not in meta:
        return
    meta["executors"] = str(Path(executors).resolve())
    from amot_mj.io import atomic_write_json

    atomic_write_json(f, meta, sort_keys=True)


def portable_config(local_file: Path, run_rel: str, executors_rel: str | None) -> bytes:
    """A run's ``config.json`` as stored: a coordinator's executors as a path relative to its
    run folder (the loader reads it so), since the scratch path means nothing elsewhere."""
    data = Path(local_file).read_bytes()
    if executors_rel is None:
        return data
    meta = parse_json(data, f"run record {local_file}")
    if not isinstance(meta, dict) or meta.get("kind") != "coordinator" or "executors" not in meta:
        return data
    meta["executors"] = relative(executors_rel, run_rel)
    return json.dumps(meta, indent=2, sort_keys=True).encode()


def fetch(store: RunStore, scratch: Path, rel: str, deps: list[str] = (),
          skip: tuple[str, ...] = (), executors_rel: str | None = None) -> Path:
    """Download the run ``rel`` (if stored) and the folders ``deps`` into ``scratch`` at the same
    relative places; a coordinator's config then names the downloaded executors. Returns the
    local run folder."""
    for d in deps:
        store.download(d, Path(scratch) / d, skip=SKIP_FOR_EVALUATION)
    local = Path(scratch) / rel
    store.download(rel, local, skip=skip)
    if executors_rel is not None:
        localise_executors(local, Path(scratch) / executors_rel)
    return local


def _stat(path: Path) -> tuple[int, int]:
    st = path.stat()
    return st.st_size, st.st_mtime_ns


class Superseded(RuntimeError):
    """Another attempt of the same training took its run folder over (this one's node was
    given up for dead): this attempt stops uploading."""


class Mirror:
    """Uploads a training's local run folder ``local`` to ``rel`` in ``store`` while it trains
    (`tick`) and after it ended (`final`). ``log`` (a local file) goes to ``log_rel`` too.

    With ``owner_rel``, the mirror first claims the run (`claim`: its token in that file) and
    uploads only while the token is still its own, so an attempt on a node Ray gave up for dead
    never overwrites the attempt that replaced it.

    With ``lease_group`` (a sweep driver's token), `claim` first takes the run's lease
    (``<rel>/.lease.json``, `amot_mj.storage.lease.Lease`): a live lease of another holder
    (not an earlier attempt under the same driver) refuses the training; every `tick` renews
    it, `final` removes it after ``summary.json``."""

    def __init__(self, store: RunStore, local: Path, rel: str, executors_rel: str | None = None,
                 log: Path | None = None, log_rel: str | None = None,
                 owner_rel: str | None = None, token: str = "",
                 lease_group: str | None = None, lease_timeout: float = LEASE_TIMEOUT):
        self.store, self.local, self.rel = store, Path(local), rel
        self.executors_rel = executors_rel
        self.log, self.log_rel = log, log_rel
        self.sent: dict[str, tuple[int, int]] = {}
        self.checkpoint: bytes | None = None
        self.stage = self.local.parent / f".{self.local.name}.stage"
        self.uploads = 0
        self.owner_rel, self.token = owner_rel, token.encode()
        self.lease = None if lease_group is None else Lease(
            store, f"{rel}/{LEASE}", f"run folder {store.url(rel)}", lease_timeout,
            group=lease_group)

    def claim(self) -> None:
        """Take the run over (before downloading it): its lease, where it has one, then its
        owner record."""
        if self.lease is not None:
            self.lease.acquire()
        if self.owner_rel is not None:
            self.store.write_bytes(self.owner_rel, self.token)

    def check_owner(self) -> None:
        """Superseded if another attempt claimed the run since; renews the lease."""
        if self.lease is not None:
            from amot_mj.locks import RunLockedError

            try:
                self.lease.renew()
            except RunLockedError as err:
                raise Superseded(str(err)) from None
        if self.owner_rel is not None:
            try:
                now = self.store.read_bytes(self.owner_rel)
            except FileNotFoundError:
                now = b""
            if now != self.token:
                raise Superseded(f"{self.store.url(self.rel)} was taken over by another attempt")

    def mark_present(self) -> None:
        """Count the files already in the local folder (just downloaded) as uploaded."""
        for sub, path in self._walk():
            self.sent[sub] = _stat(path)
        latest = self.local / CHECKPOINTS / "latest.json"
        if latest.is_file():
            self.checkpoint = latest.read_bytes()

    def _walk(self):
        if not self.local.is_dir():
            return
        for path in sorted(self.local.rglob("*")):
            if path.is_file() and not any(p.startswith(".") for p in
                                          path.relative_to(self.local).parts):
                yield path.relative_to(self.local).as_posix(), path

    def _send(self, sub: str, path: Path, data: bytes | None = None) -> None:
        stat = _stat(path)
        if sub == "config.json":
            data = portable_config(path, self.rel, self.executors_rel)
        if data is None:
            data = path.read_bytes()
        self.store.write_bytes(f"{self.rel}/{sub}", data)
        self.sent[sub] = stat
        self.uploads += 1

    def _changed(self, sub: str, path: Path) -> bool:
        try:
            return self.sent.get(sub) != _stat(path)
        except FileNotFoundError:
            return False

    def _ordinary(self) -> None:
        for sub, path in list(self._walk()):
            if sub in ("progress.csv", "summary.json") or sub.startswith(CHECKPOINTS + "/"):
                continue
            if self._changed(sub, path):
                try:
                    self._send(sub, path)
                except FileNotFoundError:  # replaced while we read it: the next tick sends it
                    pass
        if self.log is not None and self.log.is_file() and \
                self.sent.get("//log") != _stat(self.log):
            stat = _stat(self.log)
            self.store.write_bytes(self.log_rel, self.log.read_bytes())
            self.sent["//log"] = stat

    def _pair(self) -> bool:
        """Upload the newest checkpoint if it is complete and new: progress.csv (copied after
        the checkpoint, so it holds every row up to it), the checkpoint, then latest.json."""
        ck = self.local / CHECKPOINTS
        latest = ck / "latest.json"
        if not latest.is_file():
            return False
        before = latest.read_bytes()
        if before == self.checkpoint:
            return False
        try:
            t_json = latest.stat().st_mtime_ns
            data = [p for p in sorted(ck.iterdir()) if p.is_file() and p.name != "latest.json"
                    and not p.name.startswith(".")]
            if any(p.stat().st_mtime_ns > t_json for p in data):
                return False  # the trainer is between the checkpoint and its record
            shutil.rmtree(self.stage, ignore_errors=True)
            self.stage.mkdir(parents=True)
            staged = []
            for p in data:
                stat = _stat(p)
                shutil.copy2(p, self.stage / p.name)
                staged.append((f"{CHECKPOINTS}/{p.name}", self.stage / p.name, stat))
            progress = self.local / "progress.csv"
            if progress.is_file():
                shutil.copy2(progress, self.stage / "progress.csv")
            if latest.read_bytes() != before or latest.stat().st_mtime_ns != t_json or any(
                    p.stat().st_mtime_ns > t_json for p in data):
                return False  # a newer checkpoint came while we copied: the next tick sends it
        except FileNotFoundError:
            return False
        if (self.stage / "progress.csv").is_file():
            self.store.write_bytes(f"{self.rel}/progress.csv",
                                   (self.stage / "progress.csv").read_bytes())
            self.sent["progress.csv"] = (-1, -1)  # sent as staged, not as it is now
        for sub, staged_file, stat in staged:
            self.store.write_bytes(f"{self.rel}/{sub}", staged_file.read_bytes())
            self.sent[sub] = stat
        self.store.write_bytes(f"{self.rel}/{CHECKPOINTS}/latest.json", before)
        self.sent[f"{CHECKPOINTS}/latest.json"] = (len(before), t_json)
        self.checkpoint = before
        self.uploads += 1
        shutil.rmtree(self.stage, ignore_errors=True)
        return True

    def tick(self) -> None:
        """While the training runs: every changed file, and the newest complete checkpoint."""
        self.check_owner()
        self._ordinary()
        self._pair()

    def final(self) -> None:
        """After the training ended: everything that changed, ``summary.json`` last."""
        self.check_owner()
        self._ordinary()
        self._pair()
        for sub, path in list(self._walk()):
            if sub != "summary.json" and self._changed(sub, path):
                self._send(sub, path)
        summary = self.local / "summary.json"
        if summary.is_file() and self._changed("summary.json", summary):
            self._send("summary.json", summary)
        shutil.rmtree(self.stage, ignore_errors=True)
        if self.lease is not None:
            self.lease.release()
