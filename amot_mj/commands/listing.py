"""`amot-mj list presets|methods|fields|layouts`: what exists, one line each (the layouts: each
named one that ``--layout`` and ``--preset`` take, with its split)."""

from __future__ import annotations

import sys
from dataclasses import dataclass
from typing import ClassVar

from amot_mj.cli import arg, parse, run_main
from amot_mj.text import plural

WHAT = ("presets", "methods", "fields", "layouts")

METHOD_LINES = {
    "fixed": "every camera holds its initial pose (no training)",
    "greedy": "each camera turns toward the most targets it can cover (no training)",
    "scripted": "the best-angle pair rule with the midrange tracker (no training)",
    "oracle": "the ceiling: the exact best VDM2C over every grid pose, per step",
    "hrl": "the paper's hierarchy: a coordinator over frozen executors (shipped)",
    "hrl_generalist": "the hierarchy with the layout-free coordinator: any layout (shipped)",
    "mappo": "MAPPO: every camera an agent, a centralised critic (shipped)",
    "mappo_bc": "MAPPO first cloned from the scripted policy (shipped)",
    "mappo_generalist": "MAPPO with the layout-free actor and critic: any layout (shipped)",
    "mappo_bc_generalist": "the MAPPO generalist first cloned from the scripted policy (shipped)",
    "maddpg": "MADDPG: every camera an agent, Gumbel-softmax actors (shipped)",
    "hrl-oracle-assign": "diagnostic: the Oracle's assignment, the trained executors track it",
    "scripted-oracle-assign": "diagnostic: the Oracle's assignment, the mean tracker",
    "midrange-oracle-assign": "diagnostic: the Oracle's assignment, the midrange tracker",
    "scripted-pair-assign": "diagnostic: the pair rule's assignment, the mean tracker",
}


@dataclass
class Args:
    """List the presets, the methods, the config's fields or the named layouts, one line each."""

    EXAMPLES: ClassVar[tuple[str, ...]] = ("amot-mj list presets", "amot-mj list fields",
                                          "amot-mj list layouts")

    what: str = arg(help="what to list", positional=True, choices=WHAT)


def field_lines() -> list[str]:
    """Every config field: its name, type and default, and the comment beside it in `Config`."""
    import dataclasses
    import inspect
    import re

    from amot_mj.config import Config

    notes = {}
    for line in inspect.getsource(Config).splitlines():
        m = re.match(r"\s+(\w+): [^=]+=[^#]*#\s*(.+)$", line)
        if m:
            notes[m.group(1)] = m.group(2).strip()
    out = []
    for f in dataclasses.fields(Config):
        default = f.default if f.default is not dataclasses.MISSING else f.default_factory()
        note = notes.get(f.name, "")
        out.append(f"{f.name} = {default!r}" + (f"  # {note}" if note else ""))
    return out


def lines(what: str) -> list[str]:
    """The lines of ``what`` (one of `WHAT`)."""
    if what == "presets":
        from amot_mj.config import ALL_PRESETS, load_config

        out = []
        for name in ALL_PRESETS:
            cfg = load_config(name)
            occ = plural(len(cfg.occluders), "occluder") if cfg.occluders else "no occluders"
            out.append(f"{name:9s} {plural(cfg.n_cameras, 'camera')}, "
                       f"{plural(cfg.n_targets, 'target')}, {occ}, "
                       f"{cfg.arena_size:g} m arena")
        return out
    if what == "methods":
        from amot_mj.policies.registry import METHODS

        width = max(map(len, METHODS))
        return [f"{m:{width}s}  {METHOD_LINES.get(m, '')}" for m in METHODS]
    if what == "fields":
        return field_lines()
    from amot_mj.config import TABLE1_PRESETS
    from amot_mj.layouts import named_layouts

    rows = named_layouts(TABLE1_PRESETS)
    width = max(len(name) for name, *_ in rows)
    return [f"{name:{width}s}  {plural(n, 'camera')}, {plural(m, 'target')}, {mounts} mounts, "
            f"{split}" + (" (a Table I preset)" if name in TABLE1_PRESETS else "")
            for name, n, m, mounts, split in rows]


def main(argv=None):
    """Run ``amot-mj list`` with ``argv`` (default: the command line)."""
    a = parse(Args, argv)
    print("\n".join(lines(a.what)))


if __name__ == "__main__":
    sys.exit(run_main(main))
