"""`RunStore`: a storage root (a local folder, ``file://``, or a filesystem pyarrow or fsspec
opens) and the POSIX paths inside it; `canonical` and `relative` for its locations."""

from __future__ import annotations

import os
import posixpath
import time
from pathlib import Path

from amot_mj.errors import FileFormatError, UsageError
from amot_mj.extras import import_extra

SKIP_FOR_EVALUATION = ("checkpoints", "tb")  # what an evaluation of a run never reads
CHECKPOINTS = "checkpoints"


def relative(path: str, start: str) -> str:
    """``posixpath.relpath`` of two storage paths without asking for the working directory
    (a task's working directory may be gone by the time it runs)."""
    return posixpath.relpath("/" + path.lstrip("/"), "/" + start.lstrip("/"))


def _is_uri(text: str) -> bool:
    return "://" in text


SCHEMES = ("file://", "s3://", "gs://")  # the storages a sweep's runs can live in


def canonical(location: str | Path, cwd: str | Path | None = None) -> str:
    """A storage location as every node reads it: a URI kept as it is, a local path made
    absolute against ``cwd`` (default: this process's working directory) as ``file://``."""
    text = str(location)
    if not text:
        raise UsageError("--storage is empty; give a folder or a URI (file://, s3://, gs://)")
    if _is_uri(text):
        scheme = text.split("://", 1)[0].lower()
        if f"{scheme}://" not in SCHEMES:
            raise UsageError(f"--storage {text}: {scheme}:// is not a storage the sweeps keep "
                             f"runs in; give a folder or a {', '.join(SCHEMES)} URI")
        if ".." in text.split("://", 1)[1].split("/"):
            raise UsageError(f"--storage {text} has a '..' in its path; give the folder itself "
                             "(a URI is read as written on every node)")
        if text.startswith("file://"):
            path = text[len("file://"):]
            if not path.startswith("/"):
                raise UsageError(f"--storage {text}: a file:// URI needs an absolute path "
                                 "(file:///abs/path); give a plain path for a relative folder")
            return "file://" + os.path.normpath(path)
        if not text.split("://", 1)[1].strip("/"):
            raise UsageError(f"--storage {text} names no bucket or folder; give one, e.g. "
                             "s3://bucket/runs")
        return text.rstrip("/")
    path = Path(text).expanduser()
    if not path.is_absolute():
        path = Path(cwd or os.getcwd()) / path
    return "file://" + os.path.normpath(str(path))


def _pafs():
    """``pyarrow.fs``; `amot_mj.extras.MissingExtraError` naming the cluster extra without it."""
    return import_extra("pyarrow.fs", "cluster", "the run storage (--storage)")


class RunStore:
    """A storage root (see the module text). ``local`` is its folder when it is on this
    machine's filesystem (``file://`` or a path), else None."""

    def __init__(self, location: str | Path):
        pafs = _pafs()

        self.uri = canonical(location)
        self.local: Path | None = None
        if self.uri.startswith("file://"):
            self.fs, self.root = pafs.LocalFileSystem(), self.uri[len("file://"):]
            self.local = Path(self.root)
            if self.local.exists() and not self.local.is_dir():
                raise UsageError(f"--storage {self.uri} is a file; give a folder (or a URI) "
                                 "for the run folders")
            return
        try:
            self.fs, self.root = pafs.FileSystem.from_uri(self.uri)
        except (ValueError, OSError) as arrow_err:  # pyarrow's ArrowInvalid is a ValueError
            fsspec = import_extra("fsspec", "cluster", f"--storage {self.uri}")
            try:  # an ImportError here: fsspec's own backend for the scheme (s3fs, gcsfs)
                fs, self.root = fsspec.core.url_to_fs(self.uri)
                self.fs = pafs.PyFileSystem(pafs.FSSpecHandler(fs))
            except (ImportError, ValueError, OSError) as err:
                raise UsageError(f"--storage {self.uri}: no filesystem opens it (pyarrow: "
                                 f"{arrow_err}; fsspec: {err}); give a local folder, file://, "
                                 "s3:// or gs:// (with its package installed)") from None
        self.root = self.root.rstrip("/")
        self._reachable()

    def _reachable(self, timeout: float = 20.0) -> None:
        """The first answer of a remote storage, within ``timeout`` seconds (a filesystem without
        credentials or network can wait for minutes); UsageError naming the URI otherwise."""
        import threading

        out: dict = {}

        def probe():
            try:
                self.fs.get_file_info(self.root)
            except Exception as err:  # noqa: BLE001 - reported below
                out["error"] = err
            out["done"] = True

        t = threading.Thread(target=probe, daemon=True)  # a daemon never holds up the exit
        t.start()
        t.join(timeout)
        if "done" not in out:
            raise UsageError(f"--storage {self.uri}: no answer in {timeout:.0f} s; check the URI, "
                             "the network and the credentials")
        if "error" in out:
            raise UsageError(f"--storage {self.uri}: {' '.join(str(out['error']).split())[:200]}"
                             "; check the URI, the network and the credentials")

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
        pafs = _pafs()

        return self._info(rel).type == pafs.FileType.File

    def is_dir(self, rel: str) -> bool:
        """``rel`` is a stored folder."""
        pafs = _pafs()

        return self._info(rel).type == pafs.FileType.Directory

    def read_bytes(self, rel: str, limit: int | None = None) -> bytes:
        """The stored file ``rel`` (with ``limit``: at most its first ``limit`` + 1 bytes, enough
        to tell that it is longer); FileNotFoundError naming it."""
        try:
            with self.fs.open_input_stream(self.path(rel)) as f:
                return f.read() if limit is None else f.read(limit + 1)
        except FileNotFoundError:
            raise FileNotFoundError(f"{self.url(rel)} does not exist") from None

    def read_json(self, rel: str, what: str = "file", required=(),
                  fix: str = "restore it or delete the run folder to train it again") -> dict:
        """A JSON object from ``rel`` with the keys ``required``; FileFormatError otherwise."""
        from amot_mj.io import MAX_JSON_BYTES, parse_json

        try:
            data = self.read_bytes(rel, MAX_JSON_BYTES)  # a longer one is refused unread
        except FileNotFoundError:
            raise FileFormatError(f"{what} {self.url(rel)} is missing; {fix}") from None
        obj = parse_json(data, f"{what} {self.url(rel)}", fix)  # its size and depth checked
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

    def delete(self, rel: str) -> None:
        """Remove the stored file ``rel`` (nothing where it is gone already)."""
        try:
            self.fs.delete_file(self.path(rel))
        except FileNotFoundError:
            pass

    def upload(self, local: Path, rel: str) -> None:
        """Copy the local file ``local`` to ``rel``."""
        self.write_bytes(rel, Path(local).read_bytes())

    def files(self, rel: str = ".") -> list[str]:
        """Every file under ``rel`` (recursively), as paths relative to the storage root."""
        pafs = _pafs()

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
