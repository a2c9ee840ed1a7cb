"""amot_mj: active multi-object tracking for 3D reconstruction, on MuJoCo.

Public API::

    cfg = amot_mj.load_config("n4m5", episode_steps=100)
    env = amot_mj.MultiCameraEnv(cfg)
    policy = amot_mj.make_policy("greedy", env)
"""

import os
import sys
import warnings

if "MUJOCO_GL" not in os.environ:
    if "mujoco" in sys.modules:
        warnings.warn("mujoco was imported before amot_mj with MUJOCO_GL unset, so it may have "
                      "picked a windowed GL backend; offscreen renders can then fail. Set "
                      "MUJOCO_GL=egl (or osmesa) in the environment before starting Python.",
                      stacklevel=2)
    os.environ["MUJOCO_GL"] = "egl"  # headless by default; set MUJOCO_GL=osmesa to override

try:
    import mujoco  # noqa: E402,F401  (mujoco loads the GL backend named by MUJOCO_GL on import)
except (ImportError, AttributeError, RuntimeError, OSError) as _err:
    from amot_mj._gl import GL_HELP, GLUnavailableError

    raise GLUnavailableError(GL_HELP.format(gl=os.environ.get("MUJOCO_GL"), err=repr(_err))) \
        from _err

from amot_mj.config import PRESETS, Config, load_config  # noqa: E402

__all__ = ["PRESETS", "Config", "load_config"]
__version__ = "0.1.0"

from amot_mj.envs import CoordinatorEnv, ExecutorEnv, MultiCameraEnv  # noqa: E402
from amot_mj.policies import make_policy  # noqa: E402

__all__ += ["CoordinatorEnv", "ExecutorEnv", "MultiCameraEnv", "make_policy"]
