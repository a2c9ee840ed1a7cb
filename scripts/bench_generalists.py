#!/usr/bin/env python
"""Training speed of the MAPPO generalist's settings, side by side in one run: what a budget of
the generalists' sweep costs under each.

    python scripts/bench_generalists.py --json results/bench_generalists.json

Every variant trains `amot_mj.marl.mappo.train_mappo` over the training layout distribution (n
3-8, m 3-10, either mounts) for ``--steps`` control steps from scratch, with no validation, in
this process and on one torch thread; the variants run in turn, ``--rounds`` times, so a noisy
stretch of a shared machine hits them alike. It prints each variant's control steps per second
(the median over the rounds, from the run's own wall time), its speed over the first variant's,
and the core-hours one seed's generalist budget (5 x 657,120 control steps) would take at that
speed. A variant is ``name:field=value,field=value`` over `MAPPOConfig`'s fields, every one
starting from ``--base``.
"""

from __future__ import annotations

import json
import statistics
import sys
import tempfile
from dataclasses import dataclass

from amot_mj.cli import arg, parse, run_main

BUDGET = 5 * 657_120  # one seed's generalist budget: the five specialists' together
LAYOUTS = "{n: [3, 8], m: [3, 10], mounts: either}"  # the training layout distribution
BASE = "hidden=64,blocks=1,heads=4,epochs=5,minibatches=4"  # the planning table's MAPPO
VARIANTS = ["base:", "epochs 2:epochs=2", "1 minibatch:minibatches=1", "width 32:hidden=32",
            "16 copies:n_envs=16", "critic without attention:critic_blocks=0",
            "all five:epochs=2,minibatches=1,hidden=32,n_envs=16,critic_blocks=0"]


@dataclass
class Args:
    """Control steps per second of MAPPO generalist variants, and the core-hours of a budget."""

    variants: list[str] = arg(default_factory=lambda: list(VARIANTS),
                              help="name:field=value,... over MAPPOConfig (the first is the "
                                   "reference)")
    base: str = arg(BASE, "field=value,... that every variant starts from")
    steps: int = arg(3200, "control steps per variant and round")
    rounds: int = arg(2, "rounds over the variants (the median is reported)")
    layouts: str = arg(LAYOUTS, "the layout distribution, as a --set layout= value")
    json: str | None = arg(None, "also write the record as JSON here")


def _fields(text: str, where: str) -> dict:
    """``field=value,...`` as keyword arguments, each value in YAML (`amot_mj.cli.parse_set_pairs`);
    UsageError naming ``where``."""
    from amot_mj.cli import parse_set_pairs
    from amot_mj.errors import UsageError

    try:
        return parse_set_pairs(s.strip() for s in text.split(",") if s.strip())
    except UsageError as err:
        raise UsageError(f"{where}: {err}") from None


def main(argv=None) -> dict:
    a = parse(Args, argv)
    import dataclasses
    from pathlib import Path

    import torch

    from amot_mj.config import load_config
    from amot_mj.errors import ConfigError, UsageError
    from amot_mj.marl.mappo import MAPPOConfig, train_mappo
    from amot_mj.text import plural

    if a.steps < 1 or a.rounds < 1:
        raise UsageError("--steps and --rounds must be at least 1")
    names = {f.name for f in dataclasses.fields(MAPPOConfig)}
    base = _fields(a.base, "--base")
    variants = {}
    for spec in a.variants:
        name, colon, rest = spec.partition(":")
        if not colon or not name:
            raise UsageError(f"variant {spec!r} is not name:field=value,...")
        variants[name] = {**base, **_fields(rest, f"variant {name!r}")}
    for name, fields in variants.items():
        unknown = sorted(set(fields) - names)
        if unknown:
            raise UsageError(f"variant {name!r}: {unknown} are not MAPPOConfig fields "
                             f"({', '.join(sorted(names))})")
    try:
        from amot_mj.cli import parse_set_pairs

        cfg = load_config("n4m5", layout=parse_set_pairs([f"layout={a.layouts}"])["layout"])
    except ConfigError as err:
        raise UsageError(f"--layouts: {err}") from None
    torch.set_num_threads(1)
    rates = {name: [] for name in variants}
    with tempfile.TemporaryDirectory() as tmp:
        for r in range(a.rounds):
            for i, (name, fields) in enumerate(variants.items()):
                try:
                    hp = MAPPOConfig(**{**fields, "total_steps": a.steps, "eval_every": 0,
                                        "checkpoint_every": 10 ** 9, "policy": "entity"})
                except (ConfigError, TypeError) as err:
                    raise UsageError(f"variant {name!r}: {err}") from None
                res = train_mappo(cfg, Path(tmp) / f"r{r}_{i}", hp, progress=False)
                rates[name].append(res["new_steps"] / res["wall_s"])
                print(f"round {r + 1}/{a.rounds} {name}: {rates[name][-1]:.0f} steps/s",
                      file=sys.stderr)
    first = next(iter(variants))
    ref = statistics.median(rates[first])
    rows = [{"variant": name, "fields": variants[name], "steps_per_s": statistics.median(v),
             "rounds": v, "speedup": statistics.median(v) / ref,
             "budget_core_hours": BUDGET / statistics.median(v) / 3600}
            for name, v in rates.items()]
    print(f"MAPPO generalist over {a.layouts}, {plural(a.steps, 'control step')} a run, median "
          f"of {plural(a.rounds, 'round')}, one torch thread")
    print("| variant | settings | control steps / s | speed-up | one seed's budget (core-h) |")
    print("|---|---|---|---|---|")
    for row in rows:
        settings = ", ".join(f"{k} {v}" for k, v in row["fields"].items())
        print(f"| {row['variant']} | {settings} | {row['steps_per_s']:.0f} | "
              f"{row['speedup']:.2f} | {row['budget_core_hours']:.1f} |")
    record = {"layouts": a.layouts, "steps": a.steps, "rounds": a.rounds, "budget": BUDGET,
              "rows": rows}
    if a.json:
        Path(a.json).write_text(json.dumps(record, indent=1) + "\n")
    return record


if __name__ == "__main__":
    sys.exit(run_main(main))
