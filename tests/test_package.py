"""The package installs as a package: the wheel carries the MJCF and the shipped policies, and an
evaluation of the shipped hierarchy and a sweep run from a directory outside the repository."""

import json
import os
import shutil
import subprocess
import sys
import sysconfig
import time
import zipfile
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
SOURCES = ("amot_mj", "assets", "pyproject.toml", "setup.py", "MANIFEST.in", "README.md",
           "CHANGELOG.md")
# the smallest sweep: one MAPPO training of 64 steps, then its report
TINY_SWEEP = """name: tiny
presets: [n4m5]
seeds: [0]
methods:
  mappo: {total_steps: 64, args: {n_envs: 1, hidden: 8, checkpoint_every: 64, eval_every: 64,
                                  eval_episodes: 1, set: [episode_steps=20]}}
evaluate: {episodes: 2, val_episodes: 1, episode_steps: 10}
"""


def test_version_comes_from_the_package_metadata():
    from importlib.metadata import version

    import amot_mj

    assert amot_mj.__version__ == version("amot_mj")


def test_assets_are_found_without_the_environment_variable(monkeypatch):
    from amot_mj.assets import assets_dir

    monkeypatch.delenv("AMOT_MJ_ASSETS", raising=False)
    assert (assets_dir() / "arena.xml").is_file()
    assert (assets_dir() / "policies" / "hrl" / "n4m5" / "config.json").is_file()


def test_a_missing_assets_folder_is_named(monkeypatch, tmp_path):
    from amot_mj.assets import assets_dir

    monkeypatch.setenv("AMOT_MJ_ASSETS", str(tmp_path))
    with pytest.raises(FileNotFoundError, match="AMOT_MJ_ASSETS"):
        assets_dir()


def _run(cmd, **kw):
    out = subprocess.run(cmd, capture_output=True, text=True, timeout=900, **kw)
    assert out.returncode == 0, f"{cmd}\n{out.stdout[-2000:]}\n{out.stderr[-3000:]}"
    return out


@pytest.mark.slow
def test_the_wheel_installs_and_evaluates_outside_the_repository(tmp_path):
    """Build an sdist and a wheel (python -m build, from a copy of the sources), install the wheel
    into a fresh virtual environment (its dependencies from this environment's site-packages
    through a .pth file, the package itself only from the wheel), then evaluate the shipped
    hierarchy on n4m5 from a directory outside the repository with no AMOT_MJ_ASSETS, and run
    a sweep there (its training in a Ray task of the wheel's code, then its report)."""
    t0 = time.perf_counter()
    src = tmp_path / "src"
    for name in SOURCES:
        (shutil.copytree if (ROOT / name).is_dir() else shutil.copy)(
            ROOT / name, src / name, **({"ignore": shutil.ignore_patterns("__pycache__")}
                                        if (ROOT / name).is_dir() else {}))
    _run([sys.executable, "-m", "build", "--no-isolation", "--outdir", str(tmp_path / "dist"),
          str(src)])
    wheel = next((tmp_path / "dist").glob("amot_mj-*.whl"))
    names = zipfile.ZipFile(wheel).namelist()
    assert "amot_mj/_assets/arena.xml" in names and "amot_mj/_assets/rig.xml" in names
    assert "amot_mj/_assets/policies/hrl/n4m5/coordinator.pt" in names
    assert "amot_mj/presets/n4m5.yaml" in names
    t_build = time.perf_counter() - t0

    fresh = tmp_path / "fresh"
    _run([sys.executable, "-m", "venv", "--without-pip", str(fresh)])
    py = fresh / "bin" / "python"
    site = Path(_run([str(py), "-c", "import sysconfig; print(sysconfig.get_paths()['purelib'])"])
                .stdout.strip())
    env = {k: v for k, v in os.environ.items() if k not in ("PYTHONPATH", "AMOT_MJ_ASSETS")}
    _run([sys.executable, "-m", "pip", "--python", str(py), "install", "--no-deps", "--no-index",
          "-q", str(wheel)], env=env)
    assert (site / "amot_mj" / "_assets" / "arena.xml").is_file()
    # then the dependencies (mujoco, torch, ...) from this environment, after the wheel so that
    # pip never sees another amot_mj; the .pth files there (an editable amot_mj among them) are
    # not processed from a path added this way
    (site / "deps.pth").write_text(sysconfig.get_paths()["purelib"] + "\n")
    t_install = time.perf_counter() - t0 - t_build

    outside = tmp_path / "elsewhere"
    outside.mkdir()
    env["MUJOCO_GL"] = os.environ.get("MUJOCO_GL", "egl")
    check = ("import amot_mj, amot_mj.assets as a\n"
             f"assert amot_mj.__file__.startswith({str(fresh)!r}), amot_mj.__file__\n"
             f"assert str(a.assets_dir()).startswith({str(fresh)!r}), a.assets_dir()\n"
             "print(amot_mj.__version__)\n")
    version = _run([str(py), "-c", check], cwd=outside, env=env).stdout.strip()
    assert f'\nversion = "{version}"\n' in (ROOT / "pyproject.toml").read_text()
    # the console script of the wheel: the shipped hierarchy on n4m5, two evaluation episodes
    out = _run([str(fresh / "bin" / "amot-mj"), "evaluate", "--preset", "n4m5", "--methods", "hrl",
                "--episodes", "2", "--no-progress", "--out", "hrl.json"], cwd=outside, env=env)
    assert "hrl n4m5: VDM2C" in out.stdout
    result = json.loads((outside / "hrl.json").read_text())
    vdm2c = result["results"][0]["vdm2c"]["mean"]
    assert 60.0 < vdm2c <= 100.0  # the shipped hierarchy, not a stub
    t_eval = time.perf_counter() - t0 - t_build - t_install
    (outside / "tiny.yaml").write_text(TINY_SWEEP)
    out = _run([str(fresh / "bin" / "amot-mj"), "sweep", "tiny.yaml", "--max-parallel", "1"],
               cwd=outside, env=env)
    assert "sweep tiny: 1 training, 0 done, 0 to resume, 1 new" in out.stdout, out.stdout
    run = outside / "runs" / "tiny" / "seed0" / "mappo_n4m5"
    assert json.loads((run / "summary.json").read_text())["num_timesteps"] >= 64
    log = (run.parent / "logs" / "mappo_n4m5.log").read_text()
    assert "mappo n4m5 -> " in log and str(ROOT) not in log  # the training's own output
    assert (outside / "results" / "tiny" / "table1.md").is_file()
    t_sweep = time.perf_counter() - t0 - t_build - t_install - t_eval
    print(f"wheel test: build {t_build:.1f} s, install {t_install:.1f} s, "
          f"evaluate {t_eval:.1f} s, sweep {t_sweep:.1f} s")
