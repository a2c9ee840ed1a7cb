#!/usr/bin/env python
"""`amot-mj record`: the program lives in amot_mj/commands/record.py (run either way)."""

import sys

from amot_mj.cli import run_main
from amot_mj.commands.record import main

if __name__ == "__main__":
    sys.exit(run_main(main))
