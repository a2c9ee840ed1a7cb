"""The optional extras of ``pyproject.toml``, and the command that installs a missing one in the
form that fits how amot_mj was installed.

A source checkout (``pip install -e .``, or the repository on ``PYTHONPATH``) adds an extra with
``pip install -e ".[viz]"``; a regular install (the wheel, or ``pip install .``) with
``pip install "amot_mj[viz]"`` (pip keeps the installed amot_mj and adds the extra's packages).
Every error that needs an extra names it through `install_hint`.
"""

from __future__ import annotations

import importlib
import importlib.metadata
import importlib.util
import json
from pathlib import Path

from amot_mj.errors import AmotError

PACKAGE = "amot_mj"
# extra -> (import name, distribution) of the packages amot_mj's code imports from it
EXTRAS = {
    "train": (("tensorboard", "tensorboard"),),
    "cluster": (("ray", "ray"), ("pyarrow", "pyarrow"), ("fsspec", "fsspec"), ("scipy", "scipy"),
                ("rliable", "rliable"), ("arch", "arch"), ("pandas", "pandas")),
    "viz": (("rerun", "rerun-sdk"),),
    "gpu": (("warp", "warp-lang"), ("mujoco_warp", "mujoco-warp")),
    "docs": (("mkdocs", "mkdocs"),),
}


class MissingExtraError(AmotError, ImportError):
    """A package of one of amot_mj's optional extras is not installed; the message names the
    extra and the command that installs it."""


def source_root(package_dir: Path | None = None) -> Path | None:
    """The source checkout amot_mj is imported from (the folder holding its ``pyproject.toml``),
    or None when it is imported from an installed copy (site-packages)."""
    pkg = Path(package_dir) if package_dir is not None else Path(__file__).resolve().parent
    project = pkg.parent / "pyproject.toml"
    try:
        text = project.read_text()
    except OSError:
        return None
    return pkg.parent if f'name = "{PACKAGE}"' in text else None


def _direct_url() -> dict:
    """The installed distribution's ``direct_url.json`` (PEP 610), or {}."""
    try:
        text = importlib.metadata.distribution(PACKAGE).read_text("direct_url.json")
        # pip's record, not a user's file; the ground floor has no amot_mj.io: a deep one is
        # caught as the RecursionError it raises
        return json.loads(text) if text else {}
    except (importlib.metadata.PackageNotFoundError, ValueError, OSError, RecursionError):
        return {}


def install_mode() -> str:
    """``"source"`` (imported from a checkout, or installed editable) or ``"installed"`` (a
    wheel or ``pip install .`` in site-packages)."""
    if source_root() is not None:
        return "source"
    if _direct_url().get("dir_info", {}).get("editable"):
        return "source"
    return "installed"


def install_hint(extra: str | None = None) -> str:
    """The command that installs amot_mj (``extra=None``) or one of its extras, for the way it is
    installed here (`install_mode`)."""
    if extra is not None and extra not in EXTRAS and extra not in ("test", "dev"):
        raise ValueError(f"unknown extra {extra!r}; amot_mj's extras: "
                         f"{', '.join([*EXTRAS, 'test', 'dev'])}")
    if install_mode() == "source":
        hint = f'pip install -e ".[{extra}]"' if extra else "pip install -e ."
        root = source_root()
        if root is not None and Path.cwd().resolve() != root:
            hint += f" (from {root})"
        return hint
    return f'pip install "{PACKAGE}[{extra}]"' if extra else f"pip install {PACKAGE}"


def missing(extra: str) -> list[str]:
    """The distributions of ``extra`` that cannot be imported here."""
    out = []
    for module, dist in EXTRAS[extra]:
        try:
            found = importlib.util.find_spec(module) is not None
        except (ImportError, ValueError):  # a module set to None in sys.modules, or broken
            found = False
        if not found:
            out.append(dist)
    return out


def require(extra: str, what: str) -> None:
    """Raise `MissingExtraError` naming ``extra`` and its install command where one of its
    packages is missing; ``what`` is the work that needs it ("training", "amot-mj sweep")."""
    gone = missing(extra)
    if gone:
        raise MissingExtraError(f"{what} needs {', '.join(gone)} (amot_mj's {extra} extra), "
                                f"which is not installed; install it: {install_hint(extra)}")


def import_extra(module: str, extra: str, what: str):
    """Import ``module`` of ``extra``; `MissingExtraError` naming the install command where it
    is missing."""
    try:
        return importlib.import_module(module)
    except ImportError as err:
        raise MissingExtraError(f"{what} needs {module} ({err}), from amot_mj's {extra} extra; "
                                f"install it: {install_hint(extra)}") from None
