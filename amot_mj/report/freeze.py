"""The frozen protocol: ``<results>/protocol.json``, written before a sweep's test split is
first evaluated, and checked before any evaluation of it.

A freeze records the sweep file's sha256, the git tree hash of ``amot_mj/`` at ``HEAD``
(``git rev-parse HEAD:amot_mj``), the commit, and ``code_sha256``, a hash of every file of the
``amot_mj`` package. It is refused from a checkout with uncommitted changes under ``amot_mj/``.
Where the package is not in a git checkout of the project (an installed wheel), the tree hash and
the commit are null and the package's files identify the code. A test split is evaluated only
while the record matches (`check_frozen`): the sweep file's sha256 always; the tree hash and the
commit where the record has them (a freeze in a checkout is checked only from a checkout), the
package's files otherwise.

A record of the first protocol (Table I v1's) holds the sweep file's sha256 and the commit
only: it is still read (a report under the same sweep file tabulates its evaluations on file),
but no evaluation of its test split is added under it.
"""

from __future__ import annotations

import hashlib
import subprocess
from pathlib import Path

from amot_mj.errors import ProtocolError

FIELDS = ("sweep_sha256", "code_tree", "commit")  # what a check compares in a checkout


def package_root() -> Path:
    """The folder that holds this ``amot_mj`` package (a checkout's root, or site-packages)."""
    return Path(__file__).resolve().parents[2]


def _git(root: Path, *args: str) -> str | None:
    """``git args`` in ``root``: its stdout, or None when git fails or is missing."""
    try:
        r = subprocess.run(["git", "-C", str(root), *args], capture_output=True, text=True,
                           timeout=60)
    except (OSError, subprocess.SubprocessError):
        return None
    return r.stdout.rstrip() if r.returncode == 0 else None  # porcelain lines start with a space


def code_digest(root: Path) -> str:
    """The sha256 over every file of ``root``/amot_mj (relative path and bytes, in path order;
    caches left out): the code's identity where git cannot give one."""
    pkg, h = Path(root) / "amot_mj", hashlib.sha256()
    for f in sorted(p for p in pkg.rglob("*") if p.is_file() and "__pycache__" not in p.parts
                    and p.suffix not in (".pyc", ".pyo")):
        h.update(f.relative_to(pkg).as_posix().encode() + b"\0" + f.read_bytes() + b"\0")
    return h.hexdigest()


def checkout_identity(root: Path | None = None) -> dict:
    """{"code_tree", "commit", "code_sha256"} of the code at ``root`` (default: `package_root`):
    the git tree hash and commit of a checkout (both None where ``root`` is not the top of a git
    checkout holding ``amot_mj/``, such as an installed wheel), and `code_digest`.

    Raises:
        ProtocolError: ``amot_mj/`` of a checkout has uncommitted changes.
    """
    root = Path(root or package_root()).resolve()
    top = _git(root, "rev-parse", "--show-toplevel")
    tree = _git(root, "rev-parse", "HEAD:amot_mj")
    if top is None or Path(top).resolve() != root or not tree:  # an installed package
        return {"code_tree": None, "commit": None, "code_sha256": code_digest(root)}
    dirty = _git(root, "status", "--porcelain", "--", "amot_mj")
    if dirty is None or dirty:
        files = ", ".join(line[3:] for line in (dirty or "?").splitlines()[:5])
        raise ProtocolError(f"amot_mj/ has uncommitted changes ({files}): the frozen protocol "
                            "hashes the committed code; commit (or stash) them, then report")
    return {"code_tree": tree, "commit": _git(root, "rev-parse", "HEAD"),
            "code_sha256": code_digest(root)}


def sweep_digest(sweep_file) -> str:
    """The sha256 of the sweep file's bytes."""
    return hashlib.sha256(Path(sweep_file).read_bytes()).hexdigest()


def is_legacy(rec: dict) -> bool:
    """Whether ``rec`` is a first-protocol record (no code tree hash)."""
    return "code_tree" not in rec


def check_frozen(rec: dict, sweep_file, root: Path | None = None, where="protocol.json") -> None:
    """Refuse unless the sweep file's sha256, the code's tree hash and the commit all match the
    record ``rec`` (what `freeze_protocol` wrote).

    Args:
        rec: The frozen record, as ``protocol.json`` holds it. Where it has no tree hash (a
            freeze outside a checkout), the package's files (``code_sha256``) are compared
            instead of the tree hash and the commit.
        sweep_file: The sweep file now given; its sha256 is compared.
        root: The checkout whose ``amot_mj/`` is compared (default: `package_root`).
        where: The record's file, as messages name it.

    Raises:
        ProtocolError: Naming what differs and what to do; a first-protocol record (no code
            hash) never admits a new evaluation of its test split.
    """
    if is_legacy(rec):
        raise ProtocolError(f"{where} is a first-protocol record (sweep sha256 and commit, no "
                            "code tree hash): its test split was evaluated once under it and no "
                            "evaluation is added; report to a new --results folder with a "
                            "protocol 2 sweep file (protocol: 2)")
    now = {"sweep_sha256": sweep_digest(sweep_file), **checkout_identity(root)}
    what = {"sweep_sha256": ("the sweep file's sha256", f"restore the sweep file it froze "
                             f"({rec.get('sweep_file')})"),
            "code_tree": ("the git tree of amot_mj/", f"check out commit {rec.get('commit')}"),
            "commit": ("the commit", f"check out commit {rec.get('commit')}"),
            "code_sha256": ("the installed package's files (no git checkout)",
                            "install the package it froze")}
    if rec.get("code_tree") is not None and now["code_tree"] is None:
        raise ProtocolError(f"{where} was frozen in a git checkout (commit {rec.get('commit')}); "
                            "this amot_mj is not in one, so its code cannot be compared: clone "
                            "the repository, check out that commit and report there")
    keys = FIELDS if rec.get("code_tree") is not None else ("sweep_sha256", "code_sha256")
    for k in keys:
        if rec.get(k) != now[k]:
            label, fix = what[k]
            raise ProtocolError(f"{where} froze {label} {str(rec.get(k))[:12]}, this checkout "
                                f"has {str(now[k])[:12]}: the test split is evaluated only "
                                f"under the frozen protocol; {fix}, or report to a new "
                                "--results folder with a new sweep name")


def freeze_protocol(sweep_file, results_dir, root: Path | None = None) -> dict:
    """Write (or check) ``<results>/protocol.json`` before the test split is first evaluated.

    Args:
        sweep_file: The sweep file; its sha256 is recorded.
        results_dir: The sweep's results folder.
        root: The git checkout whose ``amot_mj/`` is hashed (default: `package_root`).

    Returns:
        The record: ``sweep_file``, ``sweep_sha256``, ``code_tree``, ``commit``, ``frozen_at``
        (a first-protocol record on file: as it was written).

    Raises:
        ProtocolError: A record on file froze another sweep file, code tree or commit; or the
            checkout cannot be identified (`checkout_identity`).
    """
    import datetime

    from amot_mj.io import atomic_write_json, read_json

    f = Path(results_dir) / "protocol.json"
    if f.is_file():
        rec = read_json(f, "frozen protocol", ("sweep_sha256",))
        if is_legacy(rec):  # the first protocol: its sweep file is still checked
            digest = sweep_digest(sweep_file)
            if rec["sweep_sha256"] != digest:
                raise ProtocolError(f"{f} froze another sweep file (sha256 "
                                    f"{rec['sweep_sha256'][:12]}, now {digest[:12]}): the test "
                                    "split was already evaluated under that protocol; restore "
                                    "the frozen sweep file, or report to a new --results folder "
                                    "with a new sweep name")
        else:
            check_frozen(rec, sweep_file, root, str(f))
        return rec
    rec = {"sweep_file": str(sweep_file), "sweep_sha256": sweep_digest(sweep_file),
           **checkout_identity(root),
           "frozen_at": datetime.datetime.now(datetime.timezone.utc).isoformat(timespec="seconds")}
    atomic_write_json(f, rec)
    return rec


def report_guard(split: str, sweep_file, results_dir):
    """What a report on ``split`` checks before it reads a test split: None for the development
    split (``"evaluation"``); for ``"test"``, the protocol frozen first (`freeze_protocol`) and a
    function that checks the checkout against it (`check_frozen`).

    Raises:
        ValueError: ``split`` is neither ``"test"`` nor ``"evaluation"``, or a test split has no
            ``sweep_file``.
        ProtocolError: As `freeze_protocol` raises it.
    """
    if split not in ("test", "evaluation"):
        raise ValueError(f"split={split!r} is not 'test' or 'evaluation'")
    if split != "test":
        return None
    if sweep_file is None:
        raise ValueError("a test-split report freezes the protocol: pass sweep_file")
    res = Path(results_dir)
    frozen = freeze_protocol(sweep_file, res)

    def guard():
        check_frozen(frozen, sweep_file, where=str(res / "protocol.json"))
    return guard
