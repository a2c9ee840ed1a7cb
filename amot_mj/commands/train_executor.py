"""Phase 1: train the executor model for k targets (one sub-run per k) on ExecutorEnv."""

from __future__ import annotations

import sys

from amot_mj.cli import parse, run_main
from amot_mj.train.settings import ExecutorSettings


def main(argv=None):
    """Run ``amot-mj train-executor`` with ``argv`` (default: the command line): parse the arguments
    into `ExecutorSettings`, check them, train (`amot_mj.trainers.run_executor`)."""
    settings = parse(ExecutorSettings, argv).check()
    from amot_mj.trainers import run_executor

    run_executor(settings)


if __name__ == "__main__":
    sys.exit(run_main(main))
