#!/usr/bin/env python
"""Write every results and benchmark table of README.md and docs/*.md from the committed JSON.

A page marks each generated table with a pair of HTML comments, ``<!-- NAME -->`` and
``<!-- /NAME -->``, where NAME is a key of `TABLES` (for example ``table1:vdm2c`` or
``bench:env``); everything between the two is replaced by what that table's function makes of
the JSON under ``results/``. No table between markers is edited by hand: rerun this script after
a sweep or a benchmark writes new JSON (``--check`` only reports the pages that differ, exit
status 1). To add a table, add a function to `TABLES` and its markers to a page.

The Table I functions read ``results/<sweep>/table1.json`` as ``amot_mj.report`` writes it, one
section per preset (``results[preset][section]``); a method column is any key whose value holds
``seed_means``, so new methods and new sections appear without a change here.
"""

from __future__ import annotations

import re
import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))  # the table modules beside this script

import tables_common as common  # noqa: E402  (common.ROOT: where every table reads)
from tables_common import METRICS, TableError  # noqa: E402
from tables_layouts import layouts_tables  # noqa: E402
from tables_other import (  # noqa: E402
    PAIRED_CLONE,
    PAIRED_MIDRANGE,
    against_table,
    bench_table,
    centres_table,
    generalist_dev_table,
    generalist_rates_table,
    instructions_table,
    maddpg_diagnosis_table,
    mappo_generalist_dev_table,
    paired_table,
    reconstruction_table,
    refusals_summary,
    repeat_table,
    sensing_table,
    time_table,
    wall_table,
    world_table,
)
from tables_sweep import Sweep, _sweep_tables, fixed_table, search_table  # noqa: E402

PAGES = ("README.md", "docs/*.md")


TABLES = {
    **_sweep_tables("table1_earlier"),
    **_sweep_tables("occluders"),
    "table1:search": lambda: search_table("table1"),
    "table1:fixed": lambda: fixed_table("table1"),
    "table1_earlier:search": lambda: search_table("table1_earlier"),
    "reconstruction:transfer": reconstruction_table,
    "ablation:centres": centres_table,
    "ablation:midrange": lambda: paired_table(PAIRED_MIDRANGE),
    "ablation:clone": lambda: paired_table(PAIRED_CLONE),
    "ablation:maddpg": maddpg_diagnosis_table,
    "ablation:generalist": generalist_dev_table,
    "ablation:generalist-mappo": mappo_generalist_dev_table,
    "bench:env": lambda: bench_table("results/bench.json"),
    "bench:threads": lambda: bench_table("results/bench_threads.json"),
    "bench:train": lambda: bench_table("results/bench_train.json"),
    "bench:train-n6m6": lambda: bench_table("results/bench_train_n6m6.json"),
    "bench:sensing": sensing_table,
    "bench:repeat": lambda: repeat_table([f"results/bench_repeat{i}.json" for i in (1, 2, 3)]),
    "bench:against-start": lambda: against_table("results/bench_against_start.json"),
    "bench:world": lambda: world_table("results/bench_world.json"),
    "bench:generalists": lambda: generalist_rates_table("results/bench_generalists.json"),
    "bench:generalists-combined": lambda: generalist_rates_table(
        "results/bench_generalists_combined.json"),
    "bench:instructions": lambda: instructions_table("results/instructions_against_start.json"),
    "refusals:summary": refusals_summary,
}


def parity_tables(name: str) -> dict:
    """The tables of a sweep reported on the test split: Table I and those of the rest
    (`_sweep_tables`) whose sections its table1.json holds, rliable's aggregates, the
    hierarchical paired differences, their reading and the development split."""
    s = Sweep(name)
    try:
        res = s.load()["results"]
    except TableError:  # a broken table1.json: every table says why when it is made
        res = {}
    sections = {"paired": None,  # its paired differences are the hierarchical ones
                "diagnostics": "diagnostics", "shipped": "shipped",
                "shipped-paired": "shipped_paired",
                "shipped-executors": "shipped_executors_minus_scripted", **{k: k for k in METRICS}}
    tables = {k: v for k, v in _sweep_tables(name).items()
              if (key := k.split(":", 1)[1]) not in sections
              or (sections[key] is not None and all(sections[key] in r for r in res.values()))}
    return {**tables,
            f"{name}:aggregates": lambda: s.aggregates(s.load()),
            f"{name}:hierarchical": lambda: s.hierarchical(s.load()),
            f"{name}:reading": lambda: s.reading(s.load()),
            f"{name}:time": lambda: time_table(name),
            f"{name}:development": lambda: s.development(s.load())}


if (common.ROOT / "results" / "table1" / "table1.json").is_file():  # once the parity sweep's report ran
    TABLES.update(parity_tables("table1"))
if (common.ROOT / "results" / "generalists" / "table.json").is_file():  # the table over layouts
    TABLES.update(layouts_tables("generalists"))
if (common.ROOT / "results" / "occluders_timed" / "timing.json").is_file():  # the timed cluster run
    TABLES["occluders_timed:wall"] = lambda: wall_table("results/occluders_timed/timing.json")

_MARK = re.compile(r"<!-- ([a-z0-9_-]+:[a-z0-9_-]+) -->")


def rewrite(text: str, where: str = "page", tables: dict | None = None) -> str:
    """``text`` with every marked table rewritten by its function."""
    tables = TABLES if tables is None else tables
    out, pos = [], 0
    for match in _MARK.finditer(text):
        if match.start() < pos:
            continue  # inside a block already rewritten
        name = match.group(1)
        if name not in tables:
            raise TableError(f"{where}: unknown table {name!r}; known: {sorted(tables)}")
        end = text.find(f"<!-- /{name} -->", match.end())
        if end < 0:
            raise TableError(f"{where}: table {name!r} has no closing <!-- /{name} -->")
        out += [text[pos:match.end()], "\n", tables[name](), "\n"]
        pos = end
    return "".join(out) + text[pos:]


def pages(root: Path | None = None) -> list[Path]:
    root = common.ROOT if root is None else root
    return [p for pattern in PAGES for p in sorted(root.glob(pattern))]


def used(root: Path | None = None) -> set[str]:
    """Table names marked on the pages."""
    return {m for p in pages(root) for m in _MARK.findall(p.read_text())}


def main(argv=None) -> int:
    from amot_mj.io import atomic_write_text

    argv = sys.argv[1:] if argv is None else argv
    if set(argv) - {"--check"}:
        print(f"error: unknown arguments {argv}; usage: docs_tables.py [--check]",
              file=sys.stderr)
        return 2
    check = "--check" in argv
    stale = []
    try:
        for page in pages():
            text = page.read_text()
            new = rewrite(text, str(page.relative_to(common.ROOT)))
            if new != text:
                stale.append(str(page.relative_to(common.ROOT)))
                if not check:
                    atomic_write_text(page, new)
    except TableError as err:
        print(f"error: {err}", file=sys.stderr)
        return 2
    verb = "differ from the JSON" if check else "rewritten"
    print(f"{len(stale)} page{'' if len(stale) == 1 else 's'} {verb}"
          + (f": {', '.join(stale)}" if stale else ""))
    return 1 if check and stale else 0


if __name__ == "__main__":
    sys.exit(main())
