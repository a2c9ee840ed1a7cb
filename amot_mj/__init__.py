"""amot_mj: active multi-object tracking for 3D reconstruction, on MuJoCo.

Public API::

    cfg = amot_mj.load_config("n4m5", episode_steps=100)
    env = amot_mj.MultiCameraEnv(cfg)
    policy = amot_mj.make_policy("greedy", env)
"""

import os

os.environ.setdefault("MUJOCO_GL", "egl")  # headless by default; set MUJOCO_GL=osmesa to override

from amot_mj.config import PRESETS, Config, load_config  # noqa: E402

__all__ = ["PRESETS", "Config", "load_config"]
__version__ = "0.1.0"

from amot_mj.envs import CoordinatorEnv, ExecutorEnv, MultiCameraEnv  # noqa: E402
from amot_mj.policies import make_policy  # noqa: E402

__all__ += ["CoordinatorEnv", "ExecutorEnv", "MultiCameraEnv", "make_policy"]
