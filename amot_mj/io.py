"""Files, written atomically and read with checks. The lowest layer: no gymnasium, no SB3.

* `atomic_write(path, write)` is the one temp-file-then-``os.replace`` writer of the project:
  a crash mid-write leaves the old file (or none), never a torn one, and never a stray temp file.
* `read_json(path, what, required)` reads a JSON object and names the file and what is wrong.
* `load_weights(path, what, required)` reads torch tensors with ``weights_only=True``.
"""

from __future__ import annotations

import json
import os
from collections.abc import Callable, Iterable
from pathlib import Path
from typing import Any

from amot_mj.errors import FileFormatError


def atomic_write(path: str | Path, write: Callable[[Path], Any]) -> Path:
    """Call ``write(tmp)`` to fill a temporary file beside ``path``, then rename it over ``path``.

    The temporary file is removed if ``write`` or the rename fails. Refuses a directory.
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
    return atomic_write(path, lambda tmp: tmp.write_text(text))


def atomic_write_bytes(path: str | Path, data: bytes) -> Path:
    return atomic_write(path, lambda tmp: tmp.write_bytes(data))


def atomic_write_json(path: str | Path, obj, **kw) -> Path:
    return atomic_write_text(path, json.dumps(obj, indent=kw.pop("indent", 2), **kw))


def read_json(path: str | Path, what: str = "file", required: Iterable[str] = (),
              fix: str = "restore it or write it again") -> dict:
    """A JSON object from ``path`` with the keys ``required``; FileFormatError otherwise."""
    path = Path(path)
    try:
        text = path.read_text()
    except FileNotFoundError:
        raise FileFormatError(f"{what} {path} is missing; {fix}") from None
    except (OSError, UnicodeDecodeError) as err:
        raise FileFormatError(f"{what} {path} cannot be read ({err}); {fix}") from None
    try:
        obj = json.loads(text)
    except json.JSONDecodeError as err:
        raise FileFormatError(f"{what} {path} is not valid JSON ({err}); {fix}") from None
    if not isinstance(obj, dict):
        raise FileFormatError(f"{what} {path} must hold a JSON object, not {type(obj).__name__}; "
                              f"{fix}")
    missing = [k for k in required if k not in obj]
    if missing:
        raise FileFormatError(f"{what} {path} lacks key(s) {missing}; {fix}")
    return obj


def load_weights(path: str | Path, what: str = "weights", required: Iterable[str] = (),
                 fix: str = "retrain or restore it"):
    """``torch.load(path, weights_only=True)`` (a dict), naming the file when it is corrupt."""
    import torch

    path = Path(path)
    if not path.is_file():
        raise FileFormatError(f"{what} {path} is missing; {fix}")
    try:
        obj = torch.load(path, map_location="cpu", weights_only=True)
    except Exception as err:  # torch raises many types for a bad file
        raise FileFormatError(f"{what} {path} is corrupt or not a torch file of amot_mj "
                              f"({type(err).__name__}: {str(err).splitlines()[0][:200]}); "
                              f"{fix}") from None
    if not isinstance(obj, dict):
        raise FileFormatError(f"{what} {path} holds a {type(obj).__name__}, not a dict; {fix}")
    missing = [k for k in required if k not in obj]
    if missing:
        raise FileFormatError(f"{what} {path} lacks key(s) {missing}; {fix}")
    return obj


def atomic_torch_save(obj, path: str | Path) -> Path:
    import torch

    return atomic_write(path, lambda tmp: torch.save(obj, tmp))
