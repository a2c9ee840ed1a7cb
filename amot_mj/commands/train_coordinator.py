"""Phase 2: train the coordinator on CoordinatorEnv over frozen executors."""

from __future__ import annotations

import sys

from amot_mj.cli import parse, run_main
from amot_mj.train.settings import CoordinatorSettings


def main(argv=None):
    """Run ``amot-mj train-coordinator`` with ``argv`` (default: the command line): parse the arguments
    into `CoordinatorSettings`, check them, train (`amot_mj.trainers.run_coordinator`)."""
    settings = parse(CoordinatorSettings, argv).check()
    from amot_mj.trainers import run_coordinator

    run_coordinator(settings)


if __name__ == "__main__":
    sys.exit(run_main(main))
