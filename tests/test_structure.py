"""Layering: lower modules never import higher ones; one atomic writer; one progress logger."""

import re
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]


def modules_after(code: str) -> set[str]:
    out = subprocess.run([sys.executable, "-c", code + "\nimport sys\nprint(' '.join(sys.modules))"],
                         capture_output=True, text=True, cwd=ROOT, timeout=120,
                         env={"MUJOCO_GL": "egl", "PATH": "/usr/bin:/bin"})
    assert out.returncode == 0, out.stderr
    return set(out.stdout.split())


def test_config_loads_no_env_frameworks():
    mods = modules_after("import amot_mj.config\namot_mj.config.load_config('n6m6')")
    assert not {"gymnasium", "pettingzoo", "dm_control", "torch", "stable_baselines3"} & mods


def test_package_import_is_light_and_api_still_works():
    mods = modules_after("import amot_mj")
    assert not {"gymnasium", "pettingzoo", "dm_control"} & mods
    mods = modules_after("import amot_mj\namot_mj.make_policy('greedy', "
                         "amot_mj.MultiCameraEnv('n4m5'))")
    assert {"gymnasium", "pettingzoo"} <= mods


def test_sim_does_not_import_render():
    mods = modules_after("import amot_mj.sim.arena, amot_mj.sim.simulation")
    assert not {m for m in mods if m.startswith("amot_mj.render")}


def test_envs_do_not_import_policies():
    mods = modules_after("from amot_mj.envs import CoordinatorEnv\nCoordinatorEnv('n4m5')")
    assert not {m for m in mods if m.startswith("amot_mj.policies")}


@pytest.mark.parametrize("algo", ["mappo", "maddpg", "hrl"])
def test_evaluating_a_trained_method_imports_no_training_code(algo):
    mods = modules_after("from amot_mj.evaluate import evaluate\n"
                         f"evaluate('n4m5', '{algo}', episodes=1, progress=False)")
    assert not {m for m in mods if m.startswith(("amot_mj.train", "amot_mj.marl.common",
                                                  "amot_mj.marl.mappo", "amot_mj.marl.maddpg"))}
    if algo != "hrl":  # SB3 (which the hierarchy's networks come from) imports it itself
        assert "torch.utils.tensorboard" not in mods


def sources():
    return [p for d in ("amot_mj", "scripts") for p in (ROOT / d).rglob("*.py")]


def test_one_atomic_writer():
    hits = [str(p.relative_to(ROOT)) for p in sources()
            if re.search(r"os\.replace\(|\.replace\(path\)|\.replace\(out\)|tmp\.replace\(",
                         p.read_text())]
    assert hits == ["amot_mj/io.py"], hits


def test_one_progress_logger():
    writers = [str(p.relative_to(ROOT)) for p in sources()
               if re.search(r'"progress\.csv".*"a"', p.read_text())]
    assert writers == ["amot_mj/train/progress.py"], writers
    from amot_mj.marl import common
    from amot_mj.train.progress import ProgressLog

    assert common.Progress is ProgressLog
