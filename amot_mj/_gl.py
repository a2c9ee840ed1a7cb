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

__all__ = ["GL_HELP", "GLUnavailableError", "import_dm_control"]


def import_dm_control(module: str = "mjcf"):
    """Import ``dm_control.<module>``; dm_control loads the MUJOCO_GL backend on import, so a
    backend that is named but missing fails here: say so, with the fix."""
    try:
        return importlib.import_module(f"dm_control.{module}")
    except (ImportError, AttributeError, RuntimeError, OSError) as err:
        raise GLUnavailableError(GL_HELP.format(gl=os.environ.get("MUJOCO_GL"), err=repr(err))) \
            from err
