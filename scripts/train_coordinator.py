#!/usr/bin/env python
"""`amot-mj train-coordinator`: the program lives in amot_mj/commands/train_coordinator.py (run either way)."""

import sys

from amot_mj.cli import run_main
from amot_mj.commands.train_coordinator import main

if __name__ == "__main__":
    sys.exit(run_main(main))
