"""Build step beyond pyproject.toml: the wheel carries the top-level assets/ (the MJCF scenes and
the shipped policies) as the package data folder ``amot_mj/_assets``. An editable install reads
them from the repository instead (`amot_mj.assets.assets_dir`)."""

import shutil
from pathlib import Path

from setuptools import setup
from setuptools.command.build_py import build_py

ASSETS = Path(__file__).resolve().parent / "assets"


class BuildPyWithAssets(build_py):
    """build_py, then assets/ copied into the built package as amot_mj/_assets."""

    def run(self):
        super().run()
        if getattr(self, "editable_mode", False):
            return
        if not (ASSETS / "arena.xml").is_file():
            raise FileNotFoundError(f"{ASSETS} has no arena.xml: build from a full checkout "
                                    "or sdist (MANIFEST.in grafts assets/)")
        target = Path(self.build_lib) / "amot_mj" / "_assets"
        shutil.rmtree(target, ignore_errors=True)
        shutil.copytree(ASSETS, target, ignore=shutil.ignore_patterns("__pycache__"))


setup(cmdclass={"build_py": BuildPyWithAssets})
