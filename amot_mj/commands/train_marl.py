"""Train the MAPPO or MADDPG baseline on MultiCameraEnv; saves under runs/<run_name>/."""

from __future__ import annotations

import sys

from amot_mj.cli import parse, run_main
from amot_mj.train.settings import MARLSettings


def main(argv=None):
    """Run ``amot-mj train-marl`` with ``argv`` (default: the command line): parse the arguments
    into `MARLSettings`, check them, train (`amot_mj.trainers.run_marl`)."""
    settings = parse(MARLSettings, argv).check()
    from amot_mj.trainers import run_marl

    run_marl(settings)


if __name__ == "__main__":
    sys.exit(run_main(main))
