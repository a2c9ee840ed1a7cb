"""The GL help text and the dm_control import, importable before mujoco (mujoco and dm_control
load the MUJOCO_GL backend on import). Lowest layer: imports nothing of amot_mj but errors."""

from __future__ import annotations

import importlib
import os

from amot_mj.errors import GLUnavailableError

GL_HELP = ("MuJoCo could not set up offscreen OpenGL (MUJOCO_GL={gl!r}): {err}. "
           "Fix: on a headless Linux machine install EGL/Mesa (Debian/Ubuntu: "
           "`apt-get install libegl1 libgl1-mesa-dri`) and run with MUJOCO_GL=egl, or install "
           "OSMesa (`apt-get install libosmesa6`) and run with MUJOCO_GL=osmesa; set MUJOCO_GL "
           "before anything imports mujoco.")

__all__ = ["GL_HELP", "GLUnavailableError", "import_dm_control", "started_as_command"]


def cwd_gone() -> str | None:
    """A message where this process's working directory was removed (Python's imports then fail
    with a bare "No such file or directory"), else None."""
    try:
        os.getcwd()
    except FileNotFoundError:
        return ("the current working directory was removed while this process ran, so Python "
                "cannot import from it; change to an existing folder (cd) and run again")
    return None


def started_as_command() -> bool:
    """Whether this Python runs one of the project's commands (``amot-mj``, ``python -m
    amot_mj.commands`` or a ``scripts/*.py`` of this source tree), not a user's own program."""
    import sys
    from pathlib import Path

    orig = list(getattr(sys, "orig_argv", []))
    if "-m" in orig[:-1] and orig[orig.index("-m") + 1] == "amot_mj.commands":
        return True  # while `python -m` imports the package, sys.argv[0] is only "-m"
    argv0 = Path(sys.argv[0]) if sys.argv and sys.argv[0] else Path()
    if argv0.name == "amot-mj" or argv0.as_posix().endswith("amot_mj/commands/__main__.py"):
        return True
    try:
        return argv0.resolve().parent == Path(__file__).resolve().parents[1] / "scripts"
    except OSError:
        return False


def import_dm_control(module: str = "mjcf"):
    """Import ``dm_control.<module>``; dm_control loads the MUJOCO_GL backend on import, so a
    backend that is named but missing fails here: say so, with the fix.

    Args:
        module: The dm_control submodule to import (``"mjcf"``, ``"mujoco"``).

    Returns:
        The imported module.

    Raises:
        GLUnavailableError: The import failed (typically a missing or broken MUJOCO_GL
            backend); the message names the backend, the error and the fix.
    """
    try:
        return importlib.import_module(f"dm_control.{module}")
    except (ImportError, AttributeError, RuntimeError, OSError) as err:
        raise GLUnavailableError(GL_HELP.format(gl=os.environ.get("MUJOCO_GL"), err=repr(err))) \
            from err
