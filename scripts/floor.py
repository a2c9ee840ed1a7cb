#!/usr/bin/env python
"""Fixed cameras (every camera holds its initial pose) beside a sweep's methods on its
development evaluation split: fixed cameras are evaluated on the same episodes as the sweep's
``results/<sweep>/eval/`` files, and each method's seed-mean VDM2C minus theirs is given with a
hierarchical-bootstrap 95% interval (training seeds and the shared episodes resampled,
`amot_mj.stats.hierarchical_paired`)::

    python scripts/floor.py --sweep sweeps/table1.yaml     # -> results/table1/fixed/

Writes ``fixed_<preset>.json`` (the evaluation) and ``paired.json`` (the comparison); the docs
table ``table1:fixed`` is written from them by ``scripts/docs_tables.py``. The test split is not
read.
"""

from __future__ import annotations

import sys
from dataclasses import dataclass
from pathlib import Path

from amot_mj.cli import arg, parse, run_main
from amot_mj.sweep.schema import SweepSpec


@dataclass
class Args:
    """Fixed cameras against every method of a sweep's development evaluation files."""

    sweep: str = arg("sweeps/table1.yaml", "the sweep file whose report's eval/ files to use")
    results: str = arg("results", "the results folder that holds <sweep name>/")
    progress: bool = arg(True, "show progress bars")


def read_evals(spec: SweepSpec, results_dir) -> tuple[dict, dict]:
    """{preset: {method: {training seed or None: per-episode VDM2C %}}} for Table I's columns,
    and each preset's (first, last) episode seed, from the report's development evaluation files
    (`amot_mj.report.names.eval_file`)."""
    import numpy as np

    from amot_mj.errors import UsageError
    from amot_mj.io import read_json
    from amot_mj.report.names import ORDER, UNTRAINED, _keys, eval_file

    methods = [m for m in ORDER if m in (*spec.methods, *UNTRAINED)]
    out, seeds = {}, {}
    for p in spec.presets:
        for m in methods:
            for _, _, s in _keys(m, p, spec.seeds):
                d = read_json(eval_file(results_dir, "evaluation", m, p, s), "evaluation file",
                              ("seeds", "per_episode"), "run the sweep's report first")
                out.setdefault(p, {}).setdefault(m, {})[s] = (
                    100 * np.asarray(d["per_episode"]["vdm2c"]))
                seeds.setdefault(p, set()).add(tuple(d["seeds"]))
    for p, s in seeds.items():
        if len(s) != 1:
            raise UsageError(f"{results_dir}: the {p} files were evaluated on different seeds "
                             f"{sorted(s)}; they cannot be paired")
    return out, {p: next(iter(s)) for p, s in seeds.items()}


def compare(spec: SweepSpec, results_dir, progress: bool = True) -> dict:
    """Evaluate fixed cameras on each preset's episodes and pair every method with them; writes
    ``<results_dir>/fixed/`` and returns the comparison."""
    import numpy as np

    from amot_mj.config import load_config
    from amot_mj.evaluate import evaluate, write_json
    from amot_mj.io import atomic_write_json
    from amot_mj.stats import hierarchical_paired

    root = Path(results_dir)
    evals, seeds = read_evals(spec, root)
    out = {"sweep": spec.name, "split": "evaluation", "presets": {}}
    for preset in evals:
        first, last = seeds[preset]
        r = evaluate(load_config(preset), "fixed", last - first + 1, first, progress=progress)
        write_json(r, root / "fixed" / f"fixed_{preset}.json")
        fixed = 100 * np.asarray(r["per_episode"]["vdm2c"])
        row = {"fixed": float(fixed.mean()), "episodes": len(fixed), "seeds": [first, last],
               "methods": {}}
        for method, runs in evals[preset].items():
            scores = np.stack(list(runs.values()))
            diff = hierarchical_paired(scores, fixed)
            row["methods"][method] = {"mean": float(scores.mean()), "diff": list(diff),
                                      "training_seeds": 0 if None in runs else len(runs)}
            print(f"{preset} {method:10} {scores.mean():6.2f}  minus fixed {diff[0]:+.2f} "
                  f"[{diff[1]:+.2f}, {diff[2]:+.2f}]", flush=True)
        out["presets"][preset] = row
    atomic_write_json(root / "fixed" / "paired.json", out)
    print(f"wrote {root / 'fixed'}")
    return out


def main(argv=None) -> dict:
    a = parse(Args, argv)
    from amot_mj.sweep import load_sweep

    spec = load_sweep(a.sweep)
    return compare(spec, Path(a.results) / spec.name, a.progress)


if __name__ == "__main__":
    sys.exit(run_main(main))
