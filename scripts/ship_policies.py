#!/usr/bin/env python
"""Copy trained policies from runs/ into assets/policies/ (what make_policy loads by default).

    assets/policies/executors/k{k}.pt|json          <- runs/executors/k{k}/best/policy.*
    assets/policies/hrl/<preset>/coordinator.pt|json, config.json
                                                    <- runs/coordinator_<preset>/best/policy.*
    assets/policies/<algo>/<preset>/policy.pt|json  <- runs/<algo>_<preset>/final/policy.*
"""

from __future__ import annotations

import shutil
import sys
from dataclasses import dataclass
from pathlib import Path

from amot_mj.cli import arg, parse, run_main
from amot_mj.config import PRESETS
from amot_mj.io import atomic_write, atomic_write_json, read_json


@dataclass
class Args:
    """Copy the best/final policies of finished runs into assets/policies/."""

    runs_dir: str = arg("runs", "where the run folders are")
    dest: str = arg("assets/policies", "destination folder")


def copy_pair(src_stem: Path, dst_stem: Path) -> None:
    dst_stem.parent.mkdir(parents=True, exist_ok=True)
    for ext in (".pt", ".json"):
        atomic_write(dst_stem.with_suffix(ext),
                     lambda tmp, ext=ext: shutil.copyfile(src_stem.with_suffix(ext), tmp))


def main(argv=None):
    a = parse(Args, argv)
    runs, dest = Path(a.runs_dir), Path(a.dest)
    shipped = []
    for k in range(1, 9):
        src = runs / "executors" / f"k{k}" / "best" / "policy"
        if src.with_suffix(".pt").is_file():
            copy_pair(src, dest / "executors" / f"k{k}")
            shipped.append(f"executor k={k}")
    for p in PRESETS:
        coord = runs / f"coordinator_{p}"
        if (coord / "best" / "policy.pt").is_file():
            copy_pair(coord / "best" / "policy", dest / "hrl" / p / "coordinator")
            meta = read_json(coord / "config.json", "run config", ("config",))
            meta["executors"] = "../../executors"  # relative to the shipped folder
            atomic_write_json(dest / "hrl" / p / "config.json", meta)
            shipped.append(f"hrl {p}")
        for algo in ("mappo", "maddpg"):
            src = runs / f"{algo}_{p}" / "final" / "policy"
            if src.with_suffix(".pt").is_file():
                copy_pair(src, dest / algo / p / "policy")
                shipped.append(f"{algo} {p}")
    print("shipped: " + (", ".join(shipped) or "nothing (no finished runs)"))


if __name__ == "__main__":
    sys.exit(run_main(main))
