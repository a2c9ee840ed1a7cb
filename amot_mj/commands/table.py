"""Table I analogue: every available method on every preset, fixed evaluation seeds.

Writes Markdown and JSON (VDM2C % mean +- std, M2C, coverage), with the Oracle as the ceiling
row and the paper's own VDM2C figures beside ours for reference.
"""

from __future__ import annotations

import sys
from dataclasses import dataclass
from pathlib import Path
from typing import ClassVar

from amot_mj.cli import arg, parse, run_main
from amot_mj.policies.names import NAMES
from amot_mj.policies.names import ORDER as ALL_ORDER
from amot_mj.policies.registry import METHODS
from amot_mj.text import plural

PAPER = {  # the paper's Table I, VDM2C %, their simulator (docs/results.md)
    "n4m5": {"greedy": "34.74 ± 5.32", "maddpg": "50.65 ± 9.51", "mappo": "55.48 ± 8.03", "hrl": "67.37 ± 5.32"},
    "n4m6": {"greedy": "34.59 ± 5.46", "maddpg": "50.49 ± 9.12", "mappo": "53.21 ± 8.05", "hrl": "65.59 ± 5.46"},
    "n4m7": {"greedy": "33.62 ± 5.81", "maddpg": "49.62 ± 9.59", "mappo": "52.80 ± 9.53", "hrl": "64.34 ± 5.81"},
    "n6m5": {"greedy": "40.88 ± 4.43", "maddpg": "52.54 ± 9.04", "mappo": "56.33 ± 7.29", "hrl": "74.82 ± 4.43"},
    "n6m6": {"greedy": "39.76 ± 4.90", "maddpg": "52.32 ± 9.90", "mappo": "56.98 ± 7.90", "hrl": "73.48 ± 4.90"},
}
ORDER = tuple(m for m in ALL_ORDER if m != "hrl_bc")  # the columns make_policy can build


@dataclass
class Args:
    """Evaluate every available method on every preset and write the Table I analogue."""

    EXAMPLES: ClassVar[tuple[str, ...]] = (
        "amot-mj table --episodes 50",
        "amot-mj table --presets n4m5 n6m6 --methods greedy hrl mappo oracle",)

    presets: list[str] = arg(default_factory=lambda: list(PAPER), help="presets (rows)")
    methods: list[str] = arg(default_factory=lambda: list(ORDER), help="methods (columns)",
                             choices=METHODS)
    episodes: int = arg(50, "evaluation episodes per cell")
    seed: int = arg(1_000_000, "first evaluation seed (disjoint from training seeds < 900,000)")
    out: str = arg("results/table1", "output stem: writes <out>.md and <out>.json", path=True)
    progress: bool = arg(True, "show progress bars")


def cell(r) -> str:
    """One table cell: an evaluation result's VDM2C as ``mean ± std`` with two decimals."""
    return f"{r['vdm2c']['mean']:.2f} ± {r['vdm2c']['std']:.2f}"


def main(argv=None):
    """Entry point of the table command: evaluate every method on every preset, write the VDM2C
    table to ``--out`` (.md and .json) and print it; methods without a trained model are skipped
    and listed."""
    a = parse(Args, argv)
    from tqdm.auto import tqdm

    from amot_mj import seeds
    from amot_mj.config import load_config
    from amot_mj.errors import UsageError
    from amot_mj.evaluate import evaluate, write_json

    seeds.EVALUATION.check(a.seed, a.episodes)  # bad arguments fail before any work
    for p in a.presets:
        load_config(p)
    from amot_mj.policies import METHODS

    unknown = sorted(set(a.methods) - set(METHODS))
    if unknown:
        from amot_mj.text import noun_for

        raise UsageError(f"unknown {noun_for(len(unknown), 'method')} {unknown}; available: "
                         f"{list(METHODS)}")

    results, missing = {}, {}
    jobs = [(p, m) for p in a.presets for m in a.methods]
    for preset, method in tqdm(jobs, desc="table", disable=not a.progress):
        try:
            r = evaluate(preset, method, a.episodes, a.seed, progress=a.progress)
        except FileNotFoundError as err:
            missing.setdefault(preset, {})[method] = str(err)
            continue
        r.pop("per_episode")
        results.setdefault(preset, {})[method] = r
    methods = [m for m in a.methods if any(m in results.get(p, {}) for p in a.presets)]
    lines = [f"VDM2C % (mean ± std over {plural(a.episodes, 'episode')}, seeds {a.seed}..{a.seed + a.episodes - 1}); "
             "paper's figures in brackets (their simulator).", "",
             "| n | m | " + " | ".join(NAMES[m] for m in methods) + " |",
             "|---|---|" + "---|" * len(methods)]
    for p in a.presets:
        row = []
        for m in methods:
            r = results.get(p, {}).get(m)
            txt = cell(r) if r else "not available"
            if m in PAPER.get(p, {}):
                txt += f" [{PAPER[p][m]}]"
            row.append(txt)
        lines.append(f"| {p[1]} | {p[3]} | " + " | ".join(row) + " |")
    lines += ["", "M2C % and coverage % (>= 1 camera), mean over the same episodes:", "",
              "| preset | " + " | ".join(NAMES[m] for m in methods) + " |",
              "|---|" + "---|" * len(methods)]
    for p in a.presets:
        row = [(f"{results[p][m]['m2c']['mean']:.1f} / {results[p][m]['coverage']['mean']:.1f}"
                if m in results.get(p, {}) else "-") for m in methods]
        lines.append(f"| {p} | " + " | ".join(row) + " |")
    md = "\n".join(lines) + "\n"
    out = Path(a.out)
    out.parent.mkdir(parents=True, exist_ok=True)
    out.with_suffix(".md").write_text(md)
    write_json({"episodes": a.episodes, "seed": a.seed, "results": results, "missing": missing,
                "paper": PAPER}, out.with_suffix(".json"))
    print(md)
    for p, ms in missing.items():
        for m, why in ms.items():
            print(f"skipped {m} on {p}: {why}")
    print(f"wrote {out.with_suffix('.md')} and {out.with_suffix('.json')}")


if __name__ == "__main__":
    sys.exit(run_main(main))
