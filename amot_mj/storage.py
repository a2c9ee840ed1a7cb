"""Where a sweep's run folders live when no node shares a filesystem: a storage URI.

`RunStore` opens a local path, ``file://``, or any filesystem pyarrow (``s3://``, ``gs://``,
``hdfs://``) or fsspec knows; paths inside it are POSIX paths relative to its root, in the same
layout as a local ``runs/`` folder (``<sweep>/seed<s>/<run>/...``).

A training works in a node-local scratch folder. `fetch` downloads what it needs first (a partial
run to resume, the executors a coordinator runs over), and `Mirror` uploads its run folder while
it trains: every file as it changes, the newest checkpoint only as a consistent pair
(``progress.csv``, then the checkpoint, then ``latest.json``), and ``summary.json`` last, after
the training ended. So a training that loses its node resumes elsewhere from its last uploaded
checkpoint, and the driver tells done / partial / new from the storage alone.
"""

from __future__ import annotations

import json
import os
import posixpath
import shutil
import time
from pathlib import Path

from amot_mj.errors import FileFormatError, UsageError

SKIP_FOR_EVALUATION = ("checkpoints", "tb")  # what an evaluation of a run never reads
CHECKPOINTS = "checkpoints"


def relative(path: str, start: str) -> str:
    """``posixpath.relpath`` of two storage paths without asking for the working directory
    (a task's working directory may be gone by the time it runs)."""
    return posixpath.relpath("/" + path.lstrip("/"), "/" + start.lstrip("/"))


def _is_uri(text: str) -> bool:
    return "://" in text


def canonical(location: str | Path, cwd: str | Path | None = None) -> str:
    """A storage location as every node reads it: a URI kept as it is, a local path made
    absolute against ``cwd`` (default: this process's working directory) as ``file://``."""
    text = str(location)
    if not text:
        raise UsageError("--storage is empty; give a folder or a URI (file://, s3://, gs://)")
    if _is_uri(text):
        if text.startswith("file://"):
            path = text[len("file://"):]
            if not path.startswith("/"):
                raise UsageError(f"--storage {text}: a file:// URI needs an absolute path "
                                 "(file:///abs/path); give a plain path for a relative folder")
            return "file://" + os.path.normpath(path)
        return text.rstrip("/")
    path = Path(text).expanduser()
    if not path.is_absolute():
        path = Path(cwd or os.getcwd()) / path
    return "file://" + os.path.normpath(str(path))


class RunStore:
    """A storage root (see the module text). ``local`` is its folder when it is on this
    machine's filesystem (``file://`` or a path), else None."""

    def __init__(self, location: str | Path):
        import pyarrow.fs as pafs

        self.uri = canonical(location)
        self.local: Path | None = None
        if self.uri.startswith("file://"):
            self.fs, self.root = pafs.LocalFileSystem(), self.uri[len("file://"):]
            self.local = Path(self.root)
            return
        try:
            self.fs, self.root = pafs.FileSystem.from_uri(self.uri)
        except (ValueError, OSError) as arrow_err:  # pyarrow's ArrowInvalid is a ValueError
            try:
                import fsspec
                from pyarrow.fs import FSSpecHandler, PyFileSystem

                fs, self.root = fsspec.core.url_to_fs(self.uri)
                self.fs = PyFileSystem(FSSpecHandler(fs))
            except (ImportError, ValueError, OSError) as err:
                raise UsageError(f"--storage {self.uri}: no filesystem opens it (pyarrow: "
                                 f"{arrow_err}; fsspec: {err}); give a local folder, file://, "
                                 "s3:// or gs:// (with its package installed)") from None
        self.root = self.root.rstrip("/")

    def __repr__(self) -> str:
        return f"RunStore({self.uri!r})"

    def path(self, rel: str) -> str:
        """The filesystem path of ``rel`` (a POSIX path under the root)."""
        rel = posixpath.normpath(str(rel).replace(os.sep, "/"))
        if rel.startswith("../") or rel == ".." or rel.startswith("/"):
            raise UsageError(f"storage path {rel!r} leaves the storage root {self.uri}")
        return self.root if rel == "." else f"{self.root}/{rel}"

    def url(self, rel: str) -> str:
        """``rel`` as a URI (for messages and the manifest)."""
        return f"{self.uri}/{rel}".rstrip("/")

    def _info(self, rel: str):
        return self.fs.get_file_info(self.path(rel))

    def is_file(self, rel: str) -> bool:
        """``rel`` is a stored file."""
        import pyarrow.fs as pafs

        return self._info(rel).type == pafs.FileType.File

    def is_dir(self, rel: str) -> bool:
        """``rel`` is a stored folder."""
        import pyarrow.fs as pafs

        return self._info(rel).type == pafs.FileType.Directory

    def read_bytes(self, rel: str) -> bytes:
        """The stored file ``rel``; FileNotFoundError naming it."""
        try:
            with self.fs.open_input_stream(self.path(rel)) as f:
                return f.read()
        except FileNotFoundError:
            raise FileNotFoundError(f"{self.url(rel)} does not exist") from None

    def read_json(self, rel: str, what: str = "file", required=(),
                  fix: str = "restore it or delete the run folder to train it again") -> dict:
        """A JSON object from ``rel`` with the keys ``required``; FileFormatError otherwise."""
        try:
            obj = json.loads(self.read_bytes(rel))
        except FileNotFoundError:
            raise FileFormatError(f"{what} {self.url(rel)} is missing; {fix}") from None
        except (ValueError, RecursionError) as err:
            raise FileFormatError(f"{what} {self.url(rel)} is not valid JSON ({err}); "
                                  f"{fix}") from None
        if not isinstance(obj, dict) or not all(k in obj for k in required):
            raise FileFormatError(f"{what} {self.url(rel)} lacks {sorted(required)}; {fix}")
        return obj

    def write_bytes(self, rel: str, data: bytes) -> None:
        """Write ``rel`` whole: a local file through a temporary file and a rename (readers
        never see half a file); an object store's upload is whole by itself."""
        path = self.path(rel)
        if self.local is not None:
            from amot_mj.io import atomic_write_bytes

            atomic_write_bytes(path, data)
            return
        self.fs.create_dir(posixpath.dirname(path), recursive=True)
        with self.fs.open_output_stream(path) as f:
            f.write(data)

    def upload(self, local: Path, rel: str) -> None:
        """Copy the local file ``local`` to ``rel``."""
        self.write_bytes(rel, Path(local).read_bytes())

    def files(self, rel: str = ".") -> list[str]:
        """Every file under ``rel`` (recursively), as paths relative to the storage root."""
        import pyarrow.fs as pafs

        base = self.path(rel)
        sel = pafs.FileSelector(base, recursive=True, allow_not_found=True)
        for attempt in range(5):  # a file renamed while we list it: list again
            try:
                infos = self.fs.get_file_info(sel)
                break
            except FileNotFoundError:
                if attempt == 4:
                    raise
                time.sleep(0.2)
        out = []
        for info in infos:
            sub = relative(info.path, self.root)
            # a name starting with '.' is a write in flight (`amot_mj.io.atomic_write`)
            if info.type == pafs.FileType.File and not any(
                    p.startswith(".") for p in sub.split("/")):
                out.append(sub)
        return sorted(out)

    def download(self, rel: str, dest: Path, skip: tuple[str, ...] = ()) -> int:
        """Copy the folder ``rel`` to the local folder ``dest`` (each file through a temporary
        name, so concurrent downloads of the same folder never see half a file), leaving out
        sub-folders named in ``skip``. Returns the number of files."""
        from amot_mj.io import atomic_write_bytes

        n = 0
        for f in self.files(rel):
            sub = relative(f, posixpath.normpath(rel))
            if set(sub.split("/")[:-1]) & set(skip):
                continue
            try:
                data = self.read_bytes(f)
            except FileNotFoundError:  # replaced meanwhile; its new version is listed next time
                continue
            atomic_write_bytes(Path(dest) / sub, data)
            n += 1
        return n


def localise_executors(run_dir: Path, executors: Path) -> None:
    """Point a downloaded coordinator run's ``config.json`` at the executors downloaded beside
    it, as the training script records them (an absolute path), so the run resumes and loads
    on this node."""
    f = Path(run_dir) / "config.json"
    if not f.is_file():
        return
    meta = json.loads(f.read_text())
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
    meta = json.loads(data)
    if meta.get("kind") != "coordinator" or "executors" not in meta:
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
    never overwrites the attempt that replaced it."""

    def __init__(self, store: RunStore, local: Path, rel: str, executors_rel: str | None = None,
                 log: Path | None = None, log_rel: str | None = None,
                 owner_rel: str | None = None, token: str = ""):
        self.store, self.local, self.rel = store, Path(local), rel
        self.executors_rel = executors_rel
        self.log, self.log_rel = log, log_rel
        self.sent: dict[str, tuple[int, int]] = {}
        self.checkpoint: bytes | None = None
        self.stage = self.local.parent / f".{self.local.name}.stage"
        self.uploads = 0
        self.owner_rel, self.token = owner_rel, token.encode()

    def claim(self) -> None:
        """Take the run over (before downloading it)."""
        if self.owner_rel is not None:
            self.store.write_bytes(self.owner_rel, self.token)

    def check_owner(self) -> None:
        """Superseded if another attempt claimed the run since."""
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
