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
    "plot": ("plot", "draw a run folder's learning curves (progress, validation) to a PNG"),
    "list": ("listing", "list the presets, methods, config fields or named layouts"),
}


def usage() -> str:
    """The top-level help: every subcommand with its line.

    Returns:
        The help text, lines joined by newlines (no final newline).
    """
    width = max(map(len, COMMANDS))
    lines = ["usage: amot-mj [--threads N] SUBCOMMAND [ARGS]   (amot-mj SUBCOMMAND --help for "
             "its arguments)",
             "", "Active multi-object tracking for 3D reconstruction, on MuJoCo.", "",
             "subcommands:"]
    lines += [f"  {name:<{width}}  {text}" for name, (_, text) in COMMANDS.items()]
    lines += ["", "options:",
              "  --threads N  torch threads (default: OMP_NUM_THREADS if set, else 1: the "
              "networks are small,", "               and more threads only oversubscribe the "
              "cores)"]
    return "\n".join(lines)


def main(argv: list[str] | None = None) -> int:
    """Run ``amot-mj`` with ``argv``; returns the exit status.

    Args:
        argv: The arguments after ``amot-mj``: ``[--threads N] SUBCOMMAND [ARGS]``, or ``--help``
            or ``--version``; None: the command line (``sys.argv[1:]``).

    Returns:
        0 after the help or the version; 2 for an unknown subcommand or a bad ``--threads``
            (one line on stderr); else the subcommand's status (`amot_mj.cli.run_main`).
    """
    from amot_mj.cli import run_main

    argv = sys.argv[1:] if argv is None else list(argv)
    if not argv or argv[0] in ("-h", "--help"):
        print(usage())
        return 0
    if argv[0] in ("-V", "--version"):
        import amot_mj

        print(f"amot-mj {amot_mj.__version__}")
        return 0
    threads = None
    if argv[0] == "--threads" or argv[0].startswith("--threads="):
        value, argv = (argv[0].split("=", 1)[1], argv[1:]) if "=" in argv[0] else (
            (argv[1], argv[2:]) if len(argv) > 1 else (None, []))
        threads = _threads(value)
        if threads is None:
            return 2
        if not argv:
            print(usage())
            return 0
    name, rest = argv[0], argv[1:]
    if name not in COMMANDS:
        print(f"error: unknown subcommand {name!r}; choose one of {', '.join(COMMANDS)} "
              "(amot-mj --help)", file=sys.stderr)
        return 2
    from amot_mj import threads as torch_threads

    torch_threads.for_commands(threads)  # before the subcommand imports torch
    module = importlib.import_module(f"amot_mj.commands.{COMMANDS[name][0]}")
    # argparse's usage line, and a run folder's lock record, name the command as it was given
    saved, sys.argv = sys.argv, [f"amot-mj {name}", *rest]
    try:
        return run_main(module.main, rest)
    finally:
        sys.argv = saved


def _threads(value: str | None) -> int | None:
    """``--threads``' value as an int in 1..MAX_THREADS, or None after printing the error."""
    from amot_mj.threads import MAX_THREADS

    try:
        n = int(value) if value is not None else None
    except ValueError:
        n = None
    if n is None or not 1 <= n <= MAX_THREADS:
        print(f"error: --threads {value!r} must be an integer in 1..{MAX_THREADS} (amot-mj "
              "--help)", file=sys.stderr)
        return None
    return n
