"""Files, written atomically and read with checks. The lowest layer: no gymnasium, no SB3.

* `atomic_write(path, write)` is the one temp-file-then-``os.replace`` writer of the project:
  a crash mid-write leaves the old file (or none), never a torn one, and never a stray temp file.
* `read_json(path, what, required)` reads a JSON object and names the file and what is wrong.
* `load_weights(path, what, required)` reads torch tensors with ``weights_only=True``; every
  floating tensor must be float32 or float64 and finite.
* `parse_json(text, where)` is the one JSON parser (YAML's is `amot_mj.yaml_text.parse_yaml`): at most `MAX_JSON_BYTES` and nested at most
  `MAX_JSON_DEPTH` deep, checked before the parse (no RecursionError, no gigabyte string). It
  takes text or bytes (a lock record, a stored object); every JSON file or stored object the
  package reads goes through it (`read_json`, `amot_mj.storage.RunStore.read_json`).
"""

from __future__ import annotations

import json
import os
from collections.abc import Callable, Iterable
from pathlib import Path
from typing import Any

from amot_mj.errors import FileFormatError
from amot_mj.text import noun_for

MAX_JSON_BYTES = 64 * 2 ** 20  # a JSON file amot_mj reads (the largest written is ~100 kB)
MAX_JSON_DEPTH = 64  # nesting of arrays and objects (amot_mj writes at most 6)


def first_line(err: BaseException) -> str:
    """The first line of an exception's message ('' for an empty one), for one-line errors.

    Args:
        err: The exception; its message is stripped before it is split into lines.

    Returns:
        The message's first line, or '' where the message is empty.
    """
    lines = str(err).strip().splitlines()
    return lines[0] if lines else ""


def json_depth(text: str) -> int:
    """The deepest nesting of ``[``/``{`` in JSON text, strings skipped (linear, no recursion).

    Args:
        text: JSON text, valid or not; brackets inside quoted strings (escapes included) are not
            counted.

    Returns:
        The largest number of arrays and objects open at once; 0 for text without a bracket.
    """
    import re

    if "[" not in text and "{" not in text:
        return 0
    # strings removed (escapes included), then only the brackets kept
    bare = re.sub(r'"(?:[^"\\]|\\.)*"', "", text)
    depth = top = 0
    for ch in re.sub(r"[^\[\]{}]", "", bare):
        if ch in "[{":
            depth += 1
            top = max(top, depth)
        else:
            depth -= 1
    return top


def parse_json(text: str, where: str = "JSON text", fix: str = "write it again"):
    """``json.loads(text)`` within the budgets; FileFormatError naming ``where`` otherwise.

    Args:
        text: The JSON text, or its UTF-8 bytes: at most `MAX_JSON_BYTES` characters (bytes),
            nested at most `MAX_JSON_DEPTH` deep.
        where: What the text is, named in every error (e.g. ``"run record /x/run.json"``).
        fix: What the user should do, appended to every error.

    Returns:
        The parsed value (any JSON type).

    Raises:
        FileFormatError: ``text`` is neither a str nor bytes, is too long, is bytes that are not
            UTF-8, is too deeply nested, or is not valid JSON.
    """
    if isinstance(text, (bytes, bytearray, memoryview)):
        if len(text) > MAX_JSON_BYTES:
            raise FileFormatError(f"{where} holds {len(text)} bytes, more than the "
                                  f"{MAX_JSON_BYTES} allowed; {fix}")
        try:
            text = bytes(text).decode("utf-8")
        except UnicodeDecodeError as err:
            raise FileFormatError(f"{where} is not UTF-8 text ({err}); {fix}") from None
    if not isinstance(text, str):
        raise FileFormatError(f"{where} must be JSON text, not {type(text).__name__}; {fix}")
    if len(text) > MAX_JSON_BYTES:
        raise FileFormatError(f"{where} holds {len(text)} characters, more than the "
                              f"{MAX_JSON_BYTES} allowed; {fix}")
    depth = json_depth(text)
    if depth > MAX_JSON_DEPTH:
        raise FileFormatError(f"{where} is nested {depth} deep, more than the {MAX_JSON_DEPTH} "
                              f"allowed; {fix}")
    try:
        return json.loads(text)
    except json.JSONDecodeError as err:
        raise FileFormatError(f"{where} is not valid JSON ({err}); {fix}") from None
    except (RecursionError, ValueError) as err:  # a depth the scan above missed, huge numbers
        raise FileFormatError(f"{where} cannot be parsed ({type(err).__name__}: "
                              f"{str(err)[:200]}); {fix}") from None



def parse_record(data: bytes | str, what: str) -> tuple[dict | None, str | None]:
    """A small JSON object another process wrote (a lock's holder, a lease), read without
    raising: the object, or None and why it cannot be read.

    Args:
        data: The record's bytes or text.
        what: What it is, for the reason (``"its holder record"``).

    Returns:
        ``(record, None)``, or ``(None, reason)`` where it is not JSON within the budgets (too
        large or deep) or not an object.
    """
    try:  # the one checked parser: a torn record is told, never a RecursionError
        rec = parse_json(data, what, "")
    except ValueError as err:
        return None, str(err).rsplit(";", 1)[0]
    if not isinstance(rec, dict):
        return None, f"{what} is a JSON {type(rec).__name__}, not an object"
    return rec, None

def atomic_write(path: str | Path, write: Callable[[Path], Any]) -> Path:
    """Call ``write(tmp)`` to fill a temporary file beside ``path``, then rename it over ``path``.

    The temporary file is removed if ``write`` or the rename fails. Refuses a directory.

    Args:
        path: The file to write; missing parent folders are made.
        write: Called once with the temporary file's path (in ``path``'s folder, with its suffix);
            it writes the whole content there.

    Returns:
        ``path`` as a `pathlib.Path`.

    Raises:
        FileFormatError: ``path`` is a directory.
    """
    path = Path(path)
    if path.is_dir():
        raise FileFormatError(f"cannot write {path}: it is a directory; give a file name")
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_name(f".{path.name}.{os.getpid()}.tmp{path.suffix}")
    try:
        write(tmp)
        os.replace(tmp, path)
    finally:
        if tmp.exists():
            tmp.unlink()
    return path


def atomic_write_text(path: str | Path, text: str) -> Path:
    """Write ``text`` to ``path`` atomically (see `atomic_write`); returns the path.

    Args:
        path: The file to write.
        text: The whole content, encoded with the locale's default encoding.

    Returns:
        ``path`` as a `pathlib.Path`.
    """
    return atomic_write(path, lambda tmp: tmp.write_text(text))


def atomic_write_bytes(path: str | Path, data: bytes) -> Path:
    """Write ``data`` to ``path`` atomically (see `atomic_write`); returns the path.

    Args:
        path: The file to write.
        data: The whole content.

    Returns:
        ``path`` as a `pathlib.Path`.
    """
    return atomic_write(path, lambda tmp: tmp.write_bytes(data))


def atomic_write_json(path: str | Path, obj, **kw) -> Path:
    """Write ``obj`` as JSON to ``path`` atomically; returns the path.

    Args:
        path: The file to write.
        obj: A JSON-serialisable value.
        **kw: Keywords of ``json.dumps``; ``indent`` defaults to 2.

    Returns:
        ``path`` as a `pathlib.Path`.
    """
    return atomic_write_text(path, json.dumps(obj, indent=kw.pop("indent", 2), **kw))


def read_json(path: str | Path, what: str = "file", required: Iterable[str] = (),
              fix: str = "restore it or write it again") -> dict:
    """A JSON object from ``path`` with the keys ``required``; FileFormatError otherwise.

    Args:
        path: The JSON file, at most `MAX_JSON_BYTES` bytes.
        what: What the file is, named before its path in every error (e.g. ``"run record"``).
        required: Keys the object must hold.
        fix: What the user should do, appended to every error.

    Returns:
        The parsed JSON object.

    Raises:
        FileFormatError: The file is missing, a directory, too large, unreadable, not JSON, not an
            object, or lacks a required key.
    """
    path = Path(path)
    try:
        if path.is_dir():
            raise IsADirectoryError("it is a directory; give a file")
        size = path.stat().st_size
        if size > MAX_JSON_BYTES:
            raise FileFormatError(f"{what} {path} has {size} bytes, more than the "
                                  f"{MAX_JSON_BYTES} allowed; {fix}")
        text = path.read_text()
    except FileNotFoundError:
        raise FileFormatError(f"{what} {path} is missing; {fix}") from None
    except (OSError, UnicodeDecodeError) as err:
        raise FileFormatError(f"{what} {path} cannot be read ({err}); {fix}") from None
    obj = parse_json(text, f"{what} {path}", fix)
    if not isinstance(obj, dict):
        raise FileFormatError(f"{what} {path} must hold a JSON object, not {type(obj).__name__}; "
                              f"{fix}")
    missing = [k for k in required if k not in obj]
    if missing:
        raise FileFormatError(f"{what} {path} lacks {noun_for(len(missing), 'key')} {missing}; "
                              f"{fix}")
    return obj


def load_weights(path: str | Path, what: str = "weights", required: Iterable[str] = (),
                 fix: str = "retrain or restore it"):
    """``torch.load(path, weights_only=True)`` (a dict), naming the file when it is corrupt.

    Args:
        path: A file written by ``torch.save`` (e.g. by `atomic_torch_save`).
        what: What the file is, named before its path in every error (e.g. ``"executor weights"``).
        required: Keys the loaded dict must hold.
        fix: What the user should do, appended to every error.

    Returns:
        The loaded dict, its tensors on the CPU, every floating tensor float32 or float64 and
            finite (`check_tensors`).

    Raises:
        FileFormatError: The file is missing, cannot be loaded, holds no dict, holds a bad tensor,
            or lacks a required key.
    """
    import torch

    path = Path(path)
    if not path.is_file():
        raise FileFormatError(f"{what} {path} is missing; {fix}")
    try:
        obj = torch.load(path, map_location="cpu", weights_only=True)
    except Exception as err:  # torch raises many types for a bad file
        raise FileFormatError(f"{what} {path} is corrupt or not a torch file of amot_mj "
                              f"({type(err).__name__}: {first_line(err)[:200]}); "
                              f"{fix}") from None
    if not isinstance(obj, dict):
        raise FileFormatError(f"{what} {path} holds a {type(obj).__name__}, not a dict; {fix}")
    check_tensors(obj, f"{what} {path}", fix)
    missing = [k for k in required if k not in obj]
    if missing:
        raise FileFormatError(f"{what} {path} lacks {noun_for(len(missing), 'key')} {missing}; "
                              f"{fix}")
    return obj


def atomic_torch_save(obj, path: str | Path) -> Path:
    """``torch.save(obj)`` to ``path`` atomically (see `atomic_write`); returns the path.

    Args:
        obj: What to save: a state dict, or a dict of tensors and plain values.
        path: The file to write.

    Returns:
        ``path`` as a `pathlib.Path`.
    """
    import torch

    return atomic_write(path, lambda tmp: torch.save(obj, tmp))


def check_tensors(obj, where: str, fix: str, _depth: int = 0) -> None:
    """Every floating tensor in ``obj`` (nested dicts, lists, tuples) is float32 or float64 and
    finite; FileFormatError naming the entry otherwise (a half-precision or diverged file would
    load into float32 networks silently, or act as NaN).

    Args:
        obj: A loaded object: tensors, numbers, and dicts, lists or tuples of them; a float that is
            NaN or infinite is refused too, and so is a complex tensor.
        where: What ``obj`` came from, named in every error (e.g. ``"weights /x/model.pt"``).
        fix: What the user should do, appended to every error.
        _depth: Unused: the walk keeps a stack of its own instead of recursing.

    Raises:
        FileFormatError: A tensor of another floating or complex dtype, or a NaN or infinite value;
            the entry is named by its path of keys and indices.
    """
    import torch

    stack = [("", obj)]
    while stack:
        key, v = stack.pop()
        if isinstance(v, torch.Tensor):
            if v.is_floating_point() or v.is_complex():
                if v.dtype not in (torch.float32, torch.float64):
                    raise FileFormatError(f"{where}: tensor {key or '(top)'} is {v.dtype}; amot_mj "
                                          f"writes float32 - {fix}")
                if not bool(torch.isfinite(v).all()):
                    raise FileFormatError(f"{where}: tensor {key or '(top)'} holds NaN or "
                                          f"infinite values; {fix}")
        elif isinstance(v, dict):
            stack.extend((f"{key}.{k}" if key else str(k), x) for k, x in v.items())
        elif isinstance(v, (list, tuple)):
            stack.extend((f"{key}[{i}]", x) for i, x in enumerate(v))
        elif isinstance(v, float) and not (v == v and abs(v) != float("inf")):
            raise FileFormatError(f"{where}: entry {key} is {v}; {fix}")


def staged_path(path: str | Path) -> Path:
    """Where `write_staged` puts the new content of ``path`` before `commit_staged`.

    Args:
        path: The file a two-file commit replaces.

    Returns:
        ``.<stem>.staged<suffix>`` in ``path``'s folder.
    """
    path = Path(path)
    return path.with_name(f".{path.stem}.staged{path.suffix}")


def write_staged(path: str | Path, write: Callable[[Path], Any]) -> Path:
    """Fill ``staged_path(path)`` (atomically, flushed to disk) without touching ``path``: the
    first half of a two-file commit (a checkpoint, then its record, then `commit_staged`).

    Args:
        path: The file the staged content replaces later; left as it is.
        write: Called once with a temporary file to fill, as in `atomic_write`.

    Returns:
        The staged file's path, ``staged_path(path)``.
    """
    staged = staged_path(path)

    def fill(tmp: Path) -> None:
        write(tmp)
        fd = os.open(tmp, os.O_RDONLY)
        try:
            os.fsync(fd)
        finally:
            os.close(fd)
    return atomic_write(staged, fill)


def commit_staged(path: str | Path) -> Path:
    """Rename ``staged_path(path)`` over ``path`` (the second half of the two-file commit).

    Args:
        path: The file to replace with the content `write_staged` staged for it.

    Returns:
        ``path`` as a `pathlib.Path`.

    Raises:
        FileNotFoundError: Nothing is staged for ``path``.
    """
    os.replace(staged_path(path), path)
    return Path(path)


def sha256_file(path: str | Path) -> str:
    """The SHA-256 hex digest of the file at ``path`` (read in 1 MiB blocks).

    Args:
        path: The file to hash.

    Returns:
        The digest as 64 lower-case hex characters.
    """
    import hashlib

    h = hashlib.sha256()
    with open(path, "rb") as f:
        for block in iter(lambda: f.read(1 << 20), b""):
            h.update(block)
    return h.hexdigest()
