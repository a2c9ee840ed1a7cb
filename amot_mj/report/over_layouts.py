"""The generalists' report: one table over layouts, from a sweep with a ``table`` section
(`amot_mj.sweep.table_spec`).

Rows: the sweep's generalists (Ours (HRL), MAPPO and MAPPO + imitation, each with one set of
weights for every layout), the specialists of another sweep on the columns of their own layout,
and the untrained Scripted, Greedy, Oracle and Fixed rows. Columns: the table's layouts (the
presets, the held-out layouts zero-shot, a preset with events). Every cell of a column is
evaluated on the same episodes of one split (the protocol's test split ``test3``, read once after
the freeze, or the development evaluation split), so every difference is paired:

* the table: mean ± std over training seeds of each seed's mean VDM2C (%);
* Ours (HRL), generalist, minus every other row, per column: the hierarchical bootstrap of
  `amot_mj.stats.hierarchical_paired` (training seeds of each row, then the shared episodes);
* the Oracle-normalised summary, (score - Fixed) / (Oracle - Fixed), averaged over each group of
  columns (presets, held-out layouts, events);
* the generalist seed to ship: each generalist's best training seed on the selection split over
  the training distribution (never on a test split).

Its evaluations are cached as JSON as the Table I report's are (``<results>/<split dir>/<row>_
<column>[_seed<k>].json``), each for the training it evaluated.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np

from amot_mj.io import atomic_write_json, atomic_write_text, read_json
from amot_mj.report.names import NAMES, eval_file, run_folder
from amot_mj.sweep.table_spec import Column
from amot_mj.text import plural

ROW_KEYS = {"hrl": "hrl_generalist", "mappo": "mappo_generalist",
            "mappo_bc": "mappo_bc_generalist"}  # a sweep method -> its generalist's method key
SPECIALIST_ORDER = ("hrl", "hrl_bc", "mappo", "mappo_bc", "maddpg")
UNTRAINED_ROWS = ("scripted", "greedy", "oracle", "fixed")
REFERENCE = "hrl_generalist"  # the row every paired difference is taken against
GROUPS = ("presets", "held-out", "events", "layouts")


@dataclass(frozen=True)
class Cell:
    """One evaluation: a row on a column, for one training seed (None: an untrained row)."""

    row: str  # the row's key: a generalist's method key, a specialist's or an untrained method
    column: Column
    seed: int | None = None
    method: str = ""  # what `make_policy` builds (hrl_bc's runs load as method hrl)
    sweep: str | None = None  # whose run folders hold the run
    run_method: str = ""  # the run folder's method (`run_folder`)
    preset: str = ""  # the run folder's preset: what it was trained on


def _rows(spec) -> list[str]:
    t = spec.table
    gen = [ROW_KEYS[m] for m in ROW_KEYS if m in spec.methods]
    spec_rows = [m for m in SPECIALIST_ORDER if t.specialists and m in t.specialists.methods]
    return [*gen, *spec_rows, *UNTRAINED_ROWS]


def cells(spec) -> list[Cell]:
    """Every evaluation the table needs, on one split: the generalists and the specialists once
    per training seed and column they fill, the untrained rows once per column."""
    t, out = spec.table, []
    for col in t.columns:
        for m in ROW_KEYS:
            if m in spec.methods:
                out += [Cell(ROW_KEYS[m], col, s, ROW_KEYS[m], spec.name, m, spec.presets[0])
                        for s in spec.seeds]
        sp = t.specialists
        if sp is not None and col.layout in sp.presets:
            for m in SPECIALIST_ORDER:
                if m in sp.methods:
                    out += [Cell(m, col, s, "hrl" if m == "hrl_bc" else m, sp.sweep, m,
                                 col.layout) for s in spec.seeds]
        out += [Cell(m, col, None, m) for m in UNTRAINED_ROWS]
    return out


def selection_cells(spec) -> list[Cell]:
    """The generalists' runs on the training distribution, to choose the seed to ship."""
    col = Column(spec.presets[0], spec.presets[0])
    return [Cell(ROW_KEYS[m], col, s, ROW_KEYS[m], spec.name, m, spec.presets[0])
            for m in ROW_KEYS if m in spec.methods for s in spec.seeds]


def _item(runs, c: Cell, n: int, split: str, episode_steps) -> dict:
    item = {"method": c.method, "preset": c.column.layout, "set": dict(c.column.set),
            "episodes": n, "split": split, "episode_steps": episode_steps, "run": None,
            "executors": None}
    if c.seed is None:
        return item
    if runs.direct:
        item["run"] = str(run_folder(runs.local / c.sweep, c.run_method, c.preset, c.seed))
        return item
    rel = run_folder(Path(c.sweep), c.run_method, c.preset, c.seed)
    item["run"] = rel.as_posix()
    if c.run_method in ("hrl", "hrl_bc"):
        item["executors"] = (rel.parent / "executors").as_posix()
    return item


def evaluate_cells(spec, runs_dir, results_dir, split: str, log=print, guard=None) -> dict:
    """Every cell of the table on ``split`` and the generalists' selection-split runs, each
    evaluation not yet on file (or on file for another training) run as a Ray task.

    Args:
        spec: The sweep (with a ``table`` section).
        runs_dir: Where the run folders live, this sweep's and the specialists' sweep's.
        results_dir: The sweep's results folder.
        split: The split of the table (``"test3"`` or ``"evaluation"``).
        log: Called with each line of progress.
        guard: Called before any test-split evaluation runs (the freeze check); None refuses a
            test split with evaluations to run.

    Returns:
        {(row, column name, seed): the evaluation JSON} on ``split``, and under the key
        ``"selection"`` the same for the generalists' selection-split runs.

    Raises:
        ProtocolError: A test split is to be evaluated and there is no ``guard``.
        MissingFileError: A run folder a cell needs is missing.
    """
    from amot_mj.cluster import Runs, evaluate_all
    from amot_mj.errors import MissingFileError, ProtocolError
    from amot_mj.report.evaluation import run_fingerprint
    from amot_mj.seeds import TEST_SPLITS
    from amot_mj.sweep.protocol import selection_split
    from amot_mj.sweep.schema import EvaluateSpec

    ev = spec.evaluate or EvaluateSpec()
    runs, res = Runs.coerce(runs_dir), Path(results_dir)
    sel = selection_split(spec.protocol)
    jobs = [(c, split, ev.episodes) for c in cells(spec)]
    jobs += [(c, sel, ev.val_episodes) for c in selection_cells(spec)]
    todo, files, prints = [], {}, {}
    for c, sp, n in jobs:
        f = eval_file(res, sp, c.row, c.column.name, c.seed)
        files[(c.row, c.column.name, c.seed, sp)] = f
        key = (c.sweep, c.run_method, c.preset, c.seed)
        if key not in prints:
            prints[key] = run_fingerprint(runs, spec, c.run_method, c.preset, c.seed,
                                          sweep=c.sweep)
            if c.seed is not None and prints[key] is None:
                raise MissingFileError(
                    f"{c.row} on {c.column.name} needs the finished run "
                    f"{run_folder(Path(c.sweep), c.run_method, c.preset, c.seed)} under "
                    f"{runs_dir}: no summary.json there; train it (amot-mj sweep) first")
        if not _on_file(f, n, prints[key], c.column, ev.episode_steps):
            log(f"  evaluating {f.stem} on {plural(n, f'{sp} episode')}")
            todo.append((f, _item(runs, c, n, sp, ev.episode_steps), prints[key]))
    if any(i["split"] in TEST_SPLITS for _, i, _ in todo):
        if guard is None:
            raise ProtocolError("a test split is evaluated only after the protocol is frozen: "
                                "run the report (amot-mj sweep --split test), which checks it")
        guard()
    evaluate_all([i for _, i, _ in todo], runs, log,
                 on_result=lambda i, r: atomic_write_json(
                     todo[i][0], {**r, "column": {k: todo[i][1][k] for k in ("preset", "set")},
                                  "run_fingerprint": todo[i][2]}))
    out, chosen = {}, {}
    for (row, col, seed, sp), f in files.items():
        rec = read_json(f, "evaluation", ("per_episode", "vdm2c"))
        (out if sp == split else chosen)[(row, col, seed)] = rec
    out["selection"] = chosen
    return out


def _on_file(f: Path, episodes: int, fingerprint, col: Column, episode_steps) -> bool:
    """Whether the evaluation ``f`` can be reused: `on_file` (its episodes and training), and
    made on this column's config and overrides at this episode length."""
    from amot_mj.report.evaluation import on_file

    if not on_file(f, episodes, fingerprint):
        return False
    rec = read_json(f, "evaluation", ("episodes",))
    over = {} if episode_steps is None else {"episode_steps": episode_steps}
    return (rec.get("column") == {"preset": col.layout, "set": col.set}
            and rec.get("episode_steps") == col.config(**over).episode_steps)


def group_of(col: Column) -> str:
    """``"events"`` for a column with events on, ``"held-out"`` for a held-out layout's,
    ``"presets"`` for a preset's (`amot_mj.config.ALL_PRESETS`), else ``"layouts"``."""
    from amot_mj.config import ALL_PRESETS
    from amot_mj.layouts import held_out

    cfg = col.config()
    if cfg.events:
        return "events"
    lay = cfg.layout
    n, m = (cfg.n_cameras, cfg.n_targets) if lay is None else (lay.n, lay.m)
    if isinstance(n, int) and isinstance(m, int) and held_out(n, m):
        return "held-out"
    return "presets" if col.layout in ALL_PRESETS else "layouts"


def tables(spec, evals: dict, results_dir, split: str) -> str:
    """Markdown of the table over layouts, the paired differences against Ours (HRL),
    generalist, the Oracle-normalised summary and the seed to ship of each generalist; also
    written to ``<results>/table.md`` and ``table.json``.

    Args:
        spec: The sweep (with a ``table`` section).
        evals: What `evaluate_cells` returns.
        results_dir: The sweep's results folder.
        split: The split the table is on, as its text names it.

    Returns:
        The Markdown.
    """
    from amot_mj.stats import hierarchical_paired

    cols, rows = spec.table.columns, _rows(spec)
    seeds = spec.seeds

    def keys(row, col):
        return [(row, col.name, None)] if row in UNTRAINED_ROWS else \
            [(row, col.name, s) for s in seeds]

    def have(row, col):
        return all(k in evals for k in keys(row, col))

    def per_seed(row, col):
        return 100 * np.array([evals[k]["per_episode"]["vdm2c"] for k in keys(row, col)])

    def seed_means(row, col):
        return np.array([evals[k]["vdm2c"]["mean"] for k in keys(row, col)])

    first = next(k for k in evals if k != "selection")
    n_ep = evals[first]["episodes"]
    head = "| method | " + " | ".join(c.name for c in cols) + " |\n|---|" + "---|" * len(cols)
    lines = [f"VDM2C %: mean ± std over {plural(len(seeds), 'training seed')} of each seed's mean "
             f"over the same {plural(n_ep, f'{split} episode')} in every cell (the untrained "
             "rows have no training seed; a specialist fills the columns of its own layout).",
             "", head]
    summary = {}
    for r in rows:
        row = []
        for c in cols:
            if not have(r, c):
                row.append("-")
                continue
            v = seed_means(r, c)
            summary.setdefault(r, {})[c.name] = {"seed_means": v.tolist(), "mean": float(v.mean())}
            row.append(f"{v.mean():.2f}" if len(v) == 1 else
                       f"{v.mean():.2f} ± {v.std(ddof=1):.2f}")
        lines.append(f"| {NAMES[r]} | " + " | ".join(row) + " |")
    paired = {}
    if REFERENCE in rows:
        others = [r for r in rows if r != REFERENCE]
        lines += ["", f"{NAMES[REFERENCE]} minus each method, per column: mean difference [95% CI] "
                  "from a hierarchical bootstrap (the training seeds of each row resampled, then "
                  "the shared episodes; `amot_mj.stats.hierarchical_paired`, 10,000 resamples).",
                  "", head]
        for r in others:
            row = []
            for c in cols:
                if not (have(r, c) and have(REFERENCE, c)):
                    row.append("-")
                    continue
                d = hierarchical_paired(per_seed(REFERENCE, c), per_seed(r, c))
                paired.setdefault(r, {})[c.name] = list(d)
                row.append(f"{d[0]:+.2f} [{d[1]:+.2f}, {d[2]:+.2f}]")
            lines.append(f"| {NAMES[r]} | " + " | ".join(row) + " |")
    groups = {g: [c for c in cols if group_of(c) == g] for g in GROUPS}
    groups = {g: cs for g, cs in groups.items() if cs}
    norm = {}
    if all(have(u, c) for u in ("oracle", "fixed") for c in cols):
        lines += ["", "Oracle-normalised VDM2C, (score - Fixed) / (Oracle - Fixed), the mean over "
                  "each group's columns (0: the fixed cameras, 1: the Oracle's ceiling); a row "
                  "missing a column of the group is left out of it.", "",
                  "| method | " + " | ".join(f"{g} ({len(cs)})" for g, cs in groups.items())
                  + " |", "|---|" + "---|" * len(groups)]
        for r in rows:
            row = []
            for g, cs in groups.items():
                if not all(have(r, c) for c in cs):
                    row.append("-")
                    continue
                v = [(seed_means(r, c).mean() - seed_means("fixed", c).mean())
                     / max(seed_means("oracle", c).mean() - seed_means("fixed", c).mean(), 1e-9)
                     for c in cs]
                norm.setdefault(r, {})[g] = float(np.mean(v))
                row.append(f"{np.mean(v):.3f}")
            lines.append(f"| {NAMES[r]} | " + " | ".join(row) + " |")
    shipped = best_generalist_seeds(spec, evals["selection"])
    if shipped:
        lines += ["", "The generalist seed to ship: each generalist's best training seed on the "
                  "selection episodes over the training distribution.", ""]
        lines += [f"- {NAMES[r]}: seed {s}" for r, s in shipped.items()]
    md = "\n".join(lines) + "\n"
    res = Path(results_dir)
    atomic_write_text(res / "table.md", md)
    atomic_write_json(res / "table.json", {
        "sweep": spec.name, "seeds": seeds, "split": split, "episodes": n_ep,
        "columns": [{"name": c.name, "layout": c.layout, "set": c.set, "group": group_of(c)}
                    for c in cols],
        "results": summary, "paired_vs": REFERENCE, "paired": paired,
        "oracle_normalised": norm, "shipped_seeds": shipped})
    return md


def best_generalist_seeds(spec, selection: dict) -> dict:
    """{generalist row: its best training seed on the selection split}; ties to the lower."""
    out = {}
    for m, row in ROW_KEYS.items():
        if m in spec.methods:
            scores = {s: selection[(row, spec.presets[0], s)]["vdm2c"]["mean"] for s in spec.seeds}
            out[row] = max(scores, key=lambda s: (scores[s], -s))
    return out


def report(spec, runs_dir, results_dir, log=print, sweep_file=None, split: str = "test",
           timing: dict | None = None) -> str:
    """Evaluate and tabulate a sweep with a ``table`` section (what `amot_mj.report.report`
    does for it).

    Args:
        spec: The sweep.
        runs_dir: Where the run folders live (its own and the specialists' sweep's).
        results_dir: The sweep's results folder.
        log: Called with each line of progress.
        sweep_file: The sweep file the freeze records; needed for the test split.
        split: ``"test"``: the protocol is frozen first and its test split (``test3``) read;
            ``"evaluation"``: the development evaluation split, no freeze.
        timing: A dict that receives the wall seconds of the evaluation and of the tables.

    Returns:
        The Markdown of `tables`.

    Raises:
        ValueError: ``split`` is neither ``"test"`` nor ``"evaluation"``, or a test split has no
            ``sweep_file``.
        ProtocolError: The frozen protocol does not match (`amot_mj.report.freeze`).
    """
    import time

    from amot_mj.report.freeze import report_guard
    from amot_mj.sweep.protocol import test_split

    t0 = time.perf_counter()
    res = Path(results_dir)
    guard = report_guard(split, sweep_file, res)
    where = "development evaluation"
    if split == "test":
        split = where = test_split(spec.protocol)
    evals = evaluate_cells(spec, runs_dir, res, split, log=log, guard=guard)
    t_eval = time.perf_counter()
    from amot_mj.report.evaluation import copy_progress

    copy_progress(spec, runs_dir, res)
    md = tables(spec, evals, res, where)
    if timing is not None:
        timing.update(evaluation=t_eval - t0, tables=time.perf_counter() - t_eval)
    return md
