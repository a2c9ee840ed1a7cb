#!/usr/bin/env python
"""`amot-mj bench`: the command is amot_mj/commands/bench.py, the measurements amot_mj/bench/ (run either way)."""

import sys

from amot_mj.cli import run_main
from amot_mj.commands.bench import main

if __name__ == "__main__":
    sys.exit(run_main(main))
