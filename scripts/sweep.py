#!/usr/bin/env python
"""`amot-mj sweep`: the program lives in amot_mj/commands/sweep.py (run either way)."""

import sys

from amot_mj.cli import run_main
from amot_mj.commands.sweep import main

if __name__ == "__main__":
    sys.exit(run_main(main))
