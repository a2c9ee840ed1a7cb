#!/usr/bin/env python
"""A generalist (the hierarchy, or with ``--method mappo`` the MAPPO generalist) beside the rules
on the development layouts: the five presets and `amot_mj.layouts.DEVELOPMENT_LAYOUTS` (never a
held-out layout), on the development (evaluation) split, as one markdown table of VDM2C (x100,
mean over episodes). On the presets the shipped specialist of the same method (without a path)
runs beside it, on the same episodes.

    python scripts/generalist_dev.py --path runs/generalist --episodes 10 --out dev.json
    python scripts/generalist_dev.py --method mappo --path runs/mappo_generalist --episodes 10
"""

from __future__ import annotations

import sys
from dataclasses import dataclass

from amot_mj.cli import arg, check_out, parse, run_main
from amot_mj.errors import UsageError


@dataclass
class Args:
    """Score a generalist hierarchy and the rules on the development layouts."""

    path: str = arg("runs/generalist", "the generalist's run folder (a coordinator's, or with "
                    "--method mappo a MAPPO generalist's)")
    method: str = arg("hrl", "the generalist's method", choices=("hrl", "mappo", "mappo_bc"))
    methods: list[str] = arg(default_factory=lambda: ["scripted", "greedy"],
                             help="the rules to score beside it")
    episodes: int = arg(10, "episodes per layout and method (the evaluation split)")
    out: str | None = arg(None, "also write every result here (.json)")
    specialist: bool = arg(True, "also score the method's shipped specialist on the presets")
    progress: bool = arg(False, "show progress bars")


def layouts() -> list[str]:
    """The development layouts' names: the presets, then `DEVELOPMENT_LAYOUTS`."""
    from amot_mj.config import TABLE1_PRESETS
    from amot_mj.layouts import DEVELOPMENT_LAYOUTS

    return list(TABLE1_PRESETS) + [f"n{n}m{m}" for n, m in DEVELOPMENT_LAYOUTS]


def main(argv=None) -> dict:
    a = parse(Args, argv)
    from pathlib import Path

    from amot_mj.config import TABLE1_PRESETS, load_config
    from amot_mj.evaluate import evaluate, write_json
    from amot_mj.policies.generalist import is_generalist

    if a.method == "hrl" and not is_generalist(a.path):
        raise UsageError(f"--path {a.path}: no generalist coordinator there (its coordinator.json "
                         "or best/policy.json describes no entity policy); train one with "
                         "amot-mj train-coordinator --policy entity")
    if a.method != "hrl":
        from amot_mj.policies.marl import check_policy_folder

        check_policy_folder(a.method, a.path, "train-layouts")
    if a.out is not None:
        check_out("out", a.out, (".json",))
    rows, results = {}, {}
    for name in layouts():
        cfg = load_config(name)
        runs = [(a.method, a.method, a.path)]  # keyed by its method, as the tables read it
        if a.specialist and name in TABLE1_PRESETS:
            runs.append(("specialist", a.method, None))
        runs += [(m, m, None) for m in a.methods]
        for label, method, path in runs:
            r = evaluate(cfg, method, a.episodes, path=path, progress=a.progress)
            results[f"{label}/{name}"] = r
            rows.setdefault(label, {})[name] = r["vdm2c"]["mean"]
    head = "| method | " + " | ".join(layouts()) + " |"
    lines = [head, "|" + "---|" * (len(layouts()) + 1)]
    for method, row in rows.items():
        label = f"generalist ({a.method})" if method == a.method else method
        lines.append(f"| {label} | " + " | ".join(f"{row[x]:.2f}" if x in row else "-"
                                                  for x in layouts()) + " |")
    print("\n".join(lines))
    if a.out is not None:
        write_json({"path": str(Path(a.path)), "method": a.method, "episodes": a.episodes,
                    "results": results}, a.out)
        print(f"wrote {a.out}")
    return rows


if __name__ == "__main__":
    sys.exit(run_main(main))
