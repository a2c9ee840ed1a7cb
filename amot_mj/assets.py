"""Where the project's data lives: MJCF scenes and shipped policies under the top-level assets/."""

from __future__ import annotations

import os
from pathlib import Path


def assets_dir() -> Path:
    """The `assets/` folder (override with the environment variable AMOT_MJ_ASSETS)."""
    path = Path(os.environ.get("AMOT_MJ_ASSETS", Path(__file__).resolve().parents[1] / "assets"))
    if not (path / "arena.xml").is_file():
        raise FileNotFoundError(
            f"amot_mj assets not found at {path}: install the package from its repository with "
            "`pip install -e .`, or point AMOT_MJ_ASSETS at the repository's assets/ folder")
    return path
