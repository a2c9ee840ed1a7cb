"""Where the project's data lives: the MJCF scenes and the shipped policies.

A regular install (``pip install .``, or the wheel) carries them as the package data folder
``amot_mj/_assets``; a source checkout or an editable install reads the repository's top-level
``assets/``. The environment variable ``AMOT_MJ_ASSETS`` overrides both.
"""

from __future__ import annotations

import os
from pathlib import Path

_PACKAGED = Path(__file__).resolve().parent / "_assets"
_REPOSITORY = Path(__file__).resolve().parents[1] / "assets"


def assets_dir() -> Path:
    """The assets folder: ``AMOT_MJ_ASSETS``, else the installed package data, else the
    repository's ``assets/``.

    Returns:
        The first of those folders that holds ``arena.xml`` (with ``AMOT_MJ_ASSETS`` set, only
            that one is looked at).

    Raises:
        FileNotFoundError: None holds ``arena.xml``; the message names the places looked at and
            the fix.
    """
    if "AMOT_MJ_ASSETS" in os.environ:
        candidates = [Path(os.environ["AMOT_MJ_ASSETS"])]
    else:
        candidates = [_PACKAGED, _REPOSITORY]
    for path in candidates:
        if (path / "arena.xml").is_file():
            return path
    from amot_mj.extras import install_hint

    raise FileNotFoundError(
        f"amot_mj assets not found (looked in {', '.join(map(str, candidates))}): reinstall "
        f"the package (`{install_hint()}` carries them), or point AMOT_MJ_ASSETS at a copy of "
        "the repository's assets/ folder")
