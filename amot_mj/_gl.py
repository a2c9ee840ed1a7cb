"""The GL help text, importable before mujoco (mujoco loads the MUJOCO_GL backend on import)."""

GL_HELP = ("MuJoCo could not set up offscreen OpenGL (MUJOCO_GL={gl!r}): {err}. "
           "Fix: on a headless Linux machine install EGL/Mesa (Debian/Ubuntu: "
           "`apt-get install libegl1 libgl1-mesa-dri`) and run with MUJOCO_GL=egl, or install "
           "OSMesa (`apt-get install libosmesa6`) and run with MUJOCO_GL=osmesa; set MUJOCO_GL "
           "before anything imports mujoco.")


class GLUnavailableError(RuntimeError):
    """No OpenGL backend for offscreen rendering."""
