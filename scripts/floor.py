#!/usr/bin/env python
"""Fixed cameras (every camera holds its initial pose) beside a sweep's methods on its
development evaluation split: fixed cameras are evaluated on the same episodes as the sweep's
``results/<sweep>/eval/`` files, and each method's seed-mean VDM2C minus theirs is given with a
hierarchical-bootstrap 95% interval (training seeds and the shared episodes resampled,
`amot_mj.stats.hierarchical_paired`)::

    python scripts/floor.py --sweep table1     # -> results/table1/fixed/

Writes ``fixed_<preset>.json`` (the evaluation) and ``paired.json`` (the comparison); the docs
table ``table1:fixed`` is written from them by ``scripts/docs_tables.py``. The test split is not
read.
"""

from __future__ import annotations

import re
import sys
from dataclasses import dataclass
from pathlib import Path

from amot_mj.cli import arg, parse, run_main


@dataclass
class Args:
    """Fixed cameras against every method of a sweep's development evaluation files."""

    sweep: str = arg("table1", "the sweep whose results/<sweep>/eval/ files to compare with")
    results: str = arg("results", "the results folder that holds <sweep>/")
    progress: bool = arg(True, "show progress bars")


def read_evals(folder: Path) -> dict:
    """{preset: {method: {training seed or None: per-episode VDM2C %}}} and the seeds of every
    file, from a sweep's evaluation folder (the methods of Table I's columns only)."""
    import numpy as np

    from amot_mj.errors import UsageError
    from amot_mj.io import read_json
    from amot_mj.policies.names import ORDER

    files = sorted(folder.glob("*.json"))
    if not files:
        raise UsageError(f"{folder} holds no evaluation files; run the sweep's report first")
    out, seeds = {}, {}
    for f in files:
        d = read_json(f, "evaluation file", ("preset", "seeds", "per_episode", "split"))
        seed = re.search(r"_seed(\d+)\.json$", f.name)
        stem = f.name[:seed.start()] if seed else f.stem
        if not stem.endswith("_" + d["preset"]):
            raise UsageError(f"{f}: not named <method>_{d['preset']}[_seed<k>].json")
        method = stem[:-len(d["preset"]) - 1]  # the file's name: hrl_bc files say "hrl" inside
        if method not in ORDER:
            continue  # a diagnostic row
        if d["split"] != "evaluation":
            raise UsageError(f"{f}: split {d['split']!r}; this compares on the development "
                             "evaluation split only")
        out.setdefault(d["preset"], {}).setdefault(method, {})[
            int(seed.group(1)) if seed else None] = 100 * np.asarray(d["per_episode"]["vdm2c"])
        seeds.setdefault(d["preset"], set()).add(tuple(d["seeds"]))
    for preset, s in seeds.items():
        if len(s) != 1:
            raise UsageError(f"{folder}: the {preset} files were evaluated on different seeds "
                             f"{sorted(s)}; they cannot be paired")
    return out, {p: next(iter(s)) for p, s in seeds.items()}


def main(argv=None) -> dict:
    a = parse(Args, argv)
    import numpy as np

    from amot_mj.config import load_config
    from amot_mj.evaluate import evaluate, write_json
    from amot_mj.io import atomic_write_json
    from amot_mj.stats import hierarchical_paired

    root = Path(a.results) / a.sweep
    evals, seeds = read_evals(root / "eval")
    out = {"sweep": a.sweep, "split": "evaluation", "presets": {}}
    for preset in sorted(evals):
        first, last = seeds[preset]
        r = evaluate(load_config(preset), "fixed", last - first + 1, first, progress=a.progress)
        write_json(r, root / "fixed" / f"fixed_{preset}.json")
        fixed = 100 * np.asarray(r["per_episode"]["vdm2c"])
        row = {"fixed": float(fixed.mean()), "episodes": len(fixed), "seeds": [first, last],
               "methods": {}}
        for method, runs in evals[preset].items():
            scores = np.stack([runs[k] for k in sorted(runs, key=lambda k: (k is not None, k))])
            diff = hierarchical_paired(scores, fixed)
            row["methods"][method] = {"mean": float(scores.mean()), "training_seeds": len(runs)
                                      if None not in runs else 0, "diff": list(diff)}
            print(f"{preset} {method:10} {scores.mean():6.2f}  minus fixed {diff[0]:+.2f} "
                  f"[{diff[1]:+.2f}, {diff[2]:+.2f}]", flush=True)
        out["presets"][preset] = row
    atomic_write_json(root / "fixed" / "paired.json", out)
    print(f"wrote {root / 'fixed'}")
    return out


if __name__ == "__main__":
    sys.exit(run_main(main))
