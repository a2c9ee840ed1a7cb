"""The command line: ``amot-mj SUBCOMMAND [ARGS]`` runs the `main` of ``amot_mj.commands.<name>``,
the same program as ``scripts/<name>.py``.

`main` imports a subcommand's module only when it runs, so ``amot-mj --help`` is quick. A user
error gets one line ``error: ...`` on stderr and exit status 2 (`amot_mj.cli.run_main`).
"""

from __future__ import annotations

import importlib
import sys

# subcommand -> (module under amot_mj.commands, one line of help)
COMMANDS = {
    "evaluate": ("evaluate", "evaluate methods on a preset: VDM2C, M2C, coverage, reconstruction"),
    "train-executor": ("train_executor", "phase 1: train the executors (one model per k)"),
    "train-coordinator": ("train_coordinator", "phase 2: train a coordinator over frozen executors"),
    "train-marl": ("train_marl", "train the MAPPO or MADDPG baseline"),
    "sweep": ("sweep", "run a sweep file's trainings on Ray, then evaluate and report"),
    "render": ("render", "render a recording or a fresh rollout to MP4, headless"),
    "record": ("record", "record one rollout to a self-contained .npz"),
    "replay": ("replay", "inspect a recording in dm_control: table, --check, one view"),
    "bench": ("bench", "environment steps per second against a floor; training throughput"),
    "table": ("table", "a Table I of every available method on every preset"),
}


def usage() -> str:
    """The top-level help: every subcommand with its line."""
    width = max(map(len, COMMANDS))
    lines = ["usage: amot-mj SUBCOMMAND [ARGS]   (amot-mj SUBCOMMAND --help for its arguments)",
             "", "Active multi-object tracking for 3D reconstruction, on MuJoCo.", "",
             "subcommands:"]
    lines += [f"  {name:<{width}}  {text}" for name, (_, text) in COMMANDS.items()]
    return "\n".join(lines)


def main(argv: list[str] | None = None) -> int:
    """Run ``amot-mj`` with ``argv`` (default: the command line); returns the exit status."""
    from amot_mj.cli import run_main

    argv = sys.argv[1:] if argv is None else list(argv)
    if not argv or argv[0] in ("-h", "--help"):
        print(usage())
        return 0
    if argv[0] in ("-V", "--version"):
        import amot_mj

        print(f"amot-mj {amot_mj.__version__}")
        return 0
    name, rest = argv[0], argv[1:]
    if name not in COMMANDS:
        print(f"error: unknown subcommand {name!r}; choose one of {', '.join(COMMANDS)} "
              "(amot-mj --help)", file=sys.stderr)
        return 2
    module = importlib.import_module(f"amot_mj.commands.{COMMANDS[name][0]}")
    prog, sys.argv[0] = sys.argv[0], f"amot-mj {name}"  # argparse's usage line names the command
    try:
        return run_main(module.main, rest)
    finally:
        sys.argv[0] = prog
