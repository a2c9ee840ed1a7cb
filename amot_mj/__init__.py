"""amot_mj: active multi-object tracking for 3D reconstruction, on MuJoCo.

Public API:

```python
cfg = amot_mj.load_config("n4m5", episode_steps=100)
env = amot_mj.MultiCameraEnv(cfg)
policy = amot_mj.make_policy("greedy", env)
```

The environments and policies load on first use (PEP 562), so ``import amot_mj.config`` needs
neither gymnasium, PettingZoo nor dm_control.
"""

import importlib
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
except ModuleNotFoundError as _err:
    if _err.name != "mujoco":
        raise
    from amot_mj.extras import install_hint

    raise ModuleNotFoundError("amot_mj needs the mujoco package, which is not installed in this "
                              f"Python ({sys.executable}); install the project with "
                              f"`{install_hint()}` (or activate its virtual environment)",
                              name="mujoco") from None
except (ImportError, AttributeError, RuntimeError, OSError) as _err:
    from amot_mj._gl import GL_HELP, GLUnavailableError, cwd_gone, started_as_command

    _gone = cwd_gone()  # imports then fail with a bare ENOENT, which is no GL problem
    _msg = _gone or GL_HELP.format(gl=os.environ.get("MUJOCO_GL"), err=repr(_err))
    if started_as_command():  # `amot-mj ...` or scripts/*.py: one line, as every user error
        print(f"error: {_msg}", file=sys.stderr)
        raise SystemExit(2) from None
    if _gone:
        raise FileNotFoundError(_gone) from _err
    raise GLUnavailableError(_msg) from _err

from importlib.metadata import PackageNotFoundError, version  # noqa: E402

from amot_mj.config import (  # noqa: E402
    ALL_PRESETS,
    OCCLUDER_PRESETS,
    TABLE1_PRESETS,
    Config,
    load_config,
)

try:
    __version__ = version("amot_mj")  # the installed distribution's metadata (pyproject.toml)
except PackageNotFoundError:  # imported from a source tree that was never installed
    __version__ = "0+unknown"

_LAZY = {"CoordinatorEnv": "amot_mj.envs", "ExecutorEnv": "amot_mj.envs",
         "MultiCameraEnv": "amot_mj.envs", "make_policy": "amot_mj.policies"}
__all__ = ["TABLE1_PRESETS", "OCCLUDER_PRESETS", "ALL_PRESETS", "Config", "load_config", *_LAZY]


def __getattr__(name: str):
    if name in _LAZY:
        return getattr(importlib.import_module(_LAZY[name]), name)
    raise AttributeError(f"module 'amot_mj' has no attribute {name!r}")


def __dir__():
    return sorted(set(globals()) | set(_LAZY))
