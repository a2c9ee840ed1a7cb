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

import json
import re
import sys
from dataclasses import dataclass
from pathlib import Path

from amot_mj.policies.names import NAMES, ORDER  # the methods' names and column order

ROOT = Path(__file__).resolve().parents[1]
PAGES = ("README.md", "docs/*.md")

# The reconstruction metrics of table1.json: section -> (label, unit, format)
METRICS = {"rmse": ("RMSE", "m", ".3f"), "median_error": ("median error", "m", ".3f"),
           "within": ("within 0.5 m", "%", ".1f")}


class TableError(ValueError):
    """A page or a JSON file does not hold what its table needs."""


def _read(rel: str) -> dict:
    path = ROOT / rel
    try:
        return json.loads(path.read_text())
    except FileNotFoundError:
        raise TableError(f"{rel} is missing: rerun what writes it or drop its table") from None
    except json.JSONDecodeError as err:
        raise TableError(f"{rel} is not valid JSON ({err})") from None


def _get(d: dict, keys: tuple, where: str):
    for k in keys:
        if not isinstance(d, dict) or k not in d:
            raise TableError(f"{where}: no key {'/'.join(map(str, keys))!r}")
        d = d[k]
    return d


def _table(head: list[str], rows: list[list[str]]) -> str:
    lines = ["| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
    lines += ["| " + " | ".join(r) + " |" for r in rows]
    return "\n".join(lines)


def _mean_std(cell: dict, fmt: str = ".2f") -> str:
    v = [float(x) for x in cell["seed_means"]]
    mean = sum(v) / len(v)
    std = (sum((x - mean) ** 2 for x in v) / (len(v) - 1)) ** 0.5 if len(v) > 1 else 0.0
    return f"{mean:{fmt}} ± {std:{fmt}}"


def _ci(triple, fmt: str = "+.2f") -> str:
    mean, low, high = triple
    return f"{mean:{fmt}} [{low:{fmt}}, {high:{fmt}}]"


def _columns(per_preset: dict, keep=lambda v: True) -> list[str]:
    """Method keys over all presets, known methods first, then the rest as they appear."""
    seen = []
    for row in per_preset.values():
        seen += [k for k, v in row.items() if keep(v) and k not in seen]
    return [m for m in ORDER if m in seen] + [m for m in seen if m not in ORDER]


def _is_method(v) -> bool:
    return isinstance(v, dict) and "seed_means" in v


# ---------------------------------------------------------------- Table I (any sweep)

@dataclass
class Sweep:
    """One sweep's table1.json (``results/<name>/table1.json``)."""

    name: str

    @property
    def rel(self) -> str:
        return f"results/{self.name}/table1.json"

    def load(self) -> dict:
        d = _read(self.rel)
        _get(d, ("results",), self.rel)
        return d

    @staticmethod
    def split(d: dict) -> str:
        """The words for the split a table1.json was reported on."""
        return "test" if d.get("split") == "test" else "evaluation"

    @staticmethod
    def diagnostics_split(d: dict) -> str:
        """The diagnostic rows explain the development evaluation split (on a test report too)."""
        return "development evaluation" if d.get("split") == "test" else "evaluation"

    def caption(self, d: dict, what: str) -> str:
        seeds = len(d.get("seeds", []))
        return (f"{what}: mean ± std over {seeds} training seeds of each seed's mean over "
                f"{d.get('episodes', '?')} {self.split(d)} episodes (the untrained rows have no training "
                "seed).")

    def aggregates(self, d: dict) -> str:
        """rliable's mean and IQM over (training seed, preset) runs and the probability that
        Ours improves on each method, each with its 95% stratified-bootstrap CI."""
        agg = _get(d, ("aggregates",), self.rel)
        poi = agg.get("poi", {})
        rows = [[NAMES.get(m, m), _ci(a["mean"], ".2f"), _ci(a["iqm"], ".2f"),
                 _ci(poi[m], ".2f") if m in poi else "-"]
                for m, a in agg.items() if m != "poi"]
        return (f"Over the (training seed, preset) runs of the {self.split(d)} "
                "split, rliable's stratified bootstrap over training seeds (95% CIs): mean and "
                "IQM of VDM2C %, and the probability that Ours (HRL) scores above each method on "
                "a preset.\n\n"
                + _table(["method", "mean [95% CI]", "IQM [95% CI]",
                          "P(Ours > method) [95% CI]"], rows))

    def hierarchical(self, d: dict) -> str:
        """Ours minus each method per preset, from the hierarchical bootstrap."""
        res = d["results"]
        rows_in = {p: _get(r, ("paired",), f"{self.rel} {p}") for p, r in res.items()}
        cols = _columns(rows_in)
        rows = [[p] + [_ci(r[m]) for m in cols] for p, r in rows_in.items()]
        return (f"Ours (HRL) minus each method, {self.split(d)} split: mean "
                "difference [95% CI] from a hierarchical bootstrap (the training seeds of each "
                "method resampled, then the shared episodes; `amot_mj.stats.hierarchical_paired`)."
                "\n\n" + _table(["preset"] + [NAMES.get(m, m) for m in cols], rows))

    def reading(self, d: dict) -> str:
        """Per preset, the baselines Ours leads with the hierarchical bootstrap's 95% CI above 0,
        and the ones it does not (CI touching or below 0). Its own variant and the Oracle
        ceiling are not baselines."""
        res = d["results"]
        not_baselines = ("hrl_bc", "oracle")
        rows, every = [], 0
        for p, r in res.items():
            paired = _get(r, ("paired",), f"{self.rel} {p}")
            base = [m for m in paired if m not in not_baselines]
            lead = [m for m in base if paired[m][1] > 0]
            rest = [m for m in base if paired[m][1] <= 0]
            every += bool(base) and not rest
            rows.append([p, "no baseline" if not base else "yes" if not rest else "no",
                         ", ".join(NAMES.get(m, m) for m in lead) or "none",
                         ", ".join(f"{NAMES.get(m, m)} ({_ci(paired[m])})" for m in rest)
                         or "none"])
        return (f"Where Ours (HRL) leads every baseline on the {self.split(d)} "
                f"split: {every} of {len(res)} presets. A lead is a hierarchical-bootstrap 95% "
                "CI of Ours minus the baseline above 0 (training seeds and episodes resampled); "
                "the variant HRL + imitation and the Oracle ceiling are not baselines.\n\n"
                + _table(["preset", "leads every baseline", "leads (CI above 0)",
                          "does not lead (difference [95% CI])"], rows))

    def development(self, d: dict) -> str:
        """The development evaluation split's seed-mean VDM2C beside the test split's."""
        res = d["results"]
        rows_in = {p: _get(r, ("development",), f"{self.rel} {p}") for p, r in res.items()}
        cols = _columns(rows_in)
        rows = [[p] + [f"{r[m]:.2f}" for m in cols] for p, r in rows_in.items()]
        return ("Development evaluation split (VDM2C %, mean over training seeds): the split "
                "looked at while the recipes were developed.\n\n"
                + _table(["preset"] + [NAMES.get(m, m) for m in cols], rows))

    def methods(self, d: dict, section: str | None = None) -> str:
        """A method-by-preset table of seed means (``section`` None: VDM2C, the top level)."""
        res = d["results"]
        rows_in = {p: (r if section is None else _get(r, (section,), f"{self.rel} {p}"))
                   for p, r in res.items()}
        cols = _columns(rows_in, _is_method)
        label, unit, fmt = METRICS.get(section, ("VDM2C", "%", ".2f"))
        rows = [[p] + [_mean_std(_get(r, (m,), f"{self.rel} {p}"), fmt) for m in cols]
                for p, r in rows_in.items()]
        if section is None:
            means = d.get("mean_over_presets") or {
                m: sum(r[m]["mean"] for r in rows_in.values()) / len(rows_in) for m in cols}
            rows.append(["mean"] + [f"{means[m]:.2f}" for m in cols])
        table = _table(["preset"] + [NAMES.get(m, m) for m in cols], rows)
        return f"{self.caption(d, f'{label} ({unit})')}\n\n{table}"

    def paired(self, d: dict, section: str = "paired", what: str = "") -> str:
        res = d["results"]
        rows_in = {p: _get(r, (section,), f"{self.rel} {p}") for p, r in res.items()}
        cols = _columns(rows_in)
        rows = [[p] + [_ci(r[m]) for m in cols] for p, r in rows_in.items()]
        return (f"{what} paired on the same {self.split(d)} episodes: mean difference [95% BCa "
                "bootstrap CI] (scipy.stats.bootstrap, 10,000 resamples).\n\n"
                + _table(["preset"] + [NAMES.get(m, m) for m in cols], rows))

    def diagnostics(self, d: dict) -> str:
        res = d["results"]
        rows_in = {p: _get(r, ("diagnostics",), f"{self.rel} {p}") for p, r in res.items()}
        cols = _columns(rows_in, _is_method)
        rows = [[p] + [_mean_std(r[m]) for m in cols] for p, r in rows_in.items()]
        return (f"Diagnostic rows (VDM2C %, {d.get('episodes', '?')} "
                f"{self.diagnostics_split(d)} episodes; the "
                "trained executors' row is mean ± std over training seeds, each seed's executors "
                "given the Oracle's assignment): where a remaining gap lies.\n\n"
                + _table(["preset"] + [NAMES.get(m, m) for m in cols], rows))

    def shipped(self, d: dict) -> str:
        res = d["results"]
        rows_in = {p: _get(r, ("shipped",), f"{self.rel} {p}") for p, r in res.items()}
        cols = _columns(rows_in)
        rows = [[p] + [f"{r[m]:.2f}" for m in cols] for p, r in rows_in.items()]
        rows.append(["mean"] + [f"{sum(r[m] for r in rows_in.values()) / len(rows_in):.2f}"
                                for m in cols])
        return (f"Shipped policies (each trained method's best-validation training seed, "
                f"`results/{self.name}/shipped_seeds.json`): VDM2C % over "
                f"{d.get('episodes', '?')} {self.split(d)} episodes.\n\n"
                + _table(["preset"] + [NAMES.get(m, m) for m in cols], rows))

    def shipped_executors(self, d: dict) -> str:
        """The shipped hierarchy's executors (its seed's diagnostic) minus the scripted tracker,
        both given the Oracle's assignment."""
        seeds = list(_get(d, ("seeds",), self.rel))
        ship_rel = f"results/{self.name}/shipped_seeds.json"
        shipped = _read(ship_rel)
        rows = []
        for p, r in d["results"].items():
            seed = _get(shipped, (f"hrl/{p}",), ship_rel)
            diag = _get(r, ("diagnostics",), f"{self.rel} {p}")
            trained = _get(diag, ("hrl-oracle-assign", "seed_means"), f"{self.rel} {p}")
            scripted = _get(diag, ("scripted-oracle-assign", "mean"), f"{self.rel} {p}")
            diff = _get(r, ("shipped_executors_minus_scripted",), f"{self.rel} {p}")
            rows.append([p, f"{trained[seeds.index(seed)]:.2f}", f"{scripted:.2f}", _ci(diff)])
        return ("Given the Oracle's assignment: the shipped hierarchy's executors minus the "
                f"scripted tracker, paired on the same {self.diagnostics_split(d)} episodes: mean "
                "[95% BCa "
                "bootstrap CI].\n\n"
                + _table(["preset", "trained executors", "scripted tracker", "difference"], rows))


def _sweep_tables(name: str) -> dict:
    s = Sweep(name)
    out = {f"{name}:vdm2c": lambda: s.methods(s.load()),
           f"{name}:paired": lambda: s.paired(s.load(), what="Ours (HRL) minus each method,"),
           f"{name}:diagnostics": lambda: s.diagnostics(s.load()),
           f"{name}:shipped": lambda: s.shipped(s.load()),
           f"{name}:shipped-paired": lambda: s.paired(
               s.load(), "shipped_paired", "Shipped Ours (HRL) minus each shipped method,"),
           f"{name}:shipped-executors": lambda: s.shipped_executors(s.load())}
    for k in METRICS:
        out[f"{name}:{k}"] = lambda k=k: s.methods(s.load(), k)
    return out


def fixed_table(sweep: str = "table1") -> str:
    """Fixed cameras beside every method on the development evaluation split
    (``results/<sweep>/fixed/paired.json``, `scripts/floor.py`): each method's VDM2C and its
    difference from fixed cameras with the interval, and where a method is below or level."""
    rel = f"results/{sweep}/fixed/paired.json"
    presets = _get(_read(rel), ("presets",), rel)
    methods = [m for m in ORDER if all(m in _get(r, ("methods",), rel) for r in presets.values())]
    rows, below, level = [], [], []
    for p, r in presets.items():
        row = [p, f"{_get(r, ('fixed',), rel):.2f}"]
        for m in methods:
            d, lo, hi = _get(r, ("methods", m, "diff"), rel)
            row.append(f"{r['methods'][m]['mean']:.2f} ({d:+.2f} [{lo:+.2f}, {hi:+.2f}])")
            if hi < 0:
                below.append(f"{NAMES[m]} on {p}")
            elif lo <= 0:
                level.append(f"{NAMES[m]} on {p}")
        rows.append(row)
    episodes = sorted({r["episodes"] for r in presets.values()})
    return (f"VDM2C % on {', '.join(map(str, episodes))} development evaluation episodes per "
            "preset: fixed cameras, and each method's mean over training seeds (minus fixed "
            "cameras [hierarchical-bootstrap 95% CI over training seeds and the shared "
            "episodes]).\n\n" + _table(["preset", NAMES["fixed"]] + [NAMES[m] for m in methods],
                                       rows)
            + f"\n\nBelow fixed cameras (interval under 0): {', '.join(below) or 'none'}. "
            f"Level with them (interval across 0): {', '.join(level) or 'none'}.")


def search_table(sweep: str = "table1") -> str:
    """Every search trial: its arguments and its validation score; the chosen one in bold."""
    scores = _read(f"results/{sweep}/search/scores.json")
    choice = _read(f"results/{sweep}/search/choice.json")
    rows = []
    for key, vals in _get(scores, ("scores",), "scores.json").items():
        method, preset = key.split("/", 1)
        trials = _get(choice, ("trials", method), "choice.json")
        chosen = _get(choice, ("choice", f"{method}/*", "trial"), "choice.json")
        for t, (args, v) in enumerate(zip(trials, vals, strict=True)):
            text = ", ".join(f"{a} {x:g}" if isinstance(x, float) else f"{a} {x}"
                             for a, x in args.items())
            score = f"**{v:.2f}**" if t == chosen else f"{v:.2f}"
            rows.append([NAMES.get(method, method), preset, str(t), text, score])
    return (f"Search trials (validation VDM2C %, {scores.get('val_episodes', '?')} validation "
            "episodes each; bold: the trial chosen).\n\n"
            + _table(["method", "preset", "trial", "arguments", "validation VDM2C"], rows))


# ---------------------------------------------------------------- reconstruction, ablations

def reconstruction_table() -> str:
    """The shipped policies of the open presets on every preset (occluder presets: a transfer):
    VDM2C / RMSE / within 0.5 m over validation episodes (results/reconstruction/*.json)."""
    cells, order = {}, []
    for f in sorted((ROOT / "results" / "reconstruction").glob("*.json")):
        d = _read(str(f.relative_to(ROOT)))
        for r in _get(d, ("results",), f.name):
            p = r["preset"]
            order += [p] if p not in order else []
            cells.setdefault(p, {})[r["method"]] = (
                f"{r['vdm2c']['mean']:.2f} / {r['rmse']['mean']:.3f} / {r['within']['mean']:.1f}")
    presets = sorted(order, key=lambda p: (p.replace("-occ", ""), p))
    cols = _columns(cells)
    rows = [[p] + [cells[p].get(m, "") for m in cols] for p in presets]
    return _table(["preset: VDM2C / RMSE (m) / within 0.5 m (%)"]
                  + [NAMES.get(m, m) for m in cols], rows)


def centres_table() -> str:
    d = _read("results/recipe_development/centres.json")
    rows = []
    for p, r in _get(d, ("presets",), "centres.json").items():
        mean, mid = r["mean"], r["midrange"]
        rows.append([p, f"{mean['vdm2c']:.2f} / {mid['vdm2c']:.2f}",
                     f"{mean['executor_reward']:.3f} / {mid['executor_reward']:.3f}",
                     f"{mean['assigned_covered']:.1f} / {mid['assigned_covered']:.1f}"])
    return (f"{d.get('episodes', '?')} {d.get('split', '')} episodes per preset, the Oracle's "
            "assignment.\n\n" + _table(
                ["preset", "VDM2C mean / midrange", "eq. 3-5 reward mean / midrange",
                 "assigned pairs covered (%) mean / midrange"], rows))


def paired_table(files: dict[str, str]) -> str:
    """Rows ``label: results/recipe_development/paired/<file>.json``: A minus B per preset."""
    rows, presets, meta = [], None, None
    for label, stem in files.items():
        rel = f"results/recipe_development/paired/{stem}.json"
        d = _read(rel)
        res = _get(d, ("presets",), rel)
        presets = presets or list(res)
        meta = meta or d
        rows.append([label] + [_ci(_get(res, (p, "diff"), rel)) for p in presets])
    caption = (f"A minus `{meta['b']}`, paired on {meta['episodes']} {meta['split']} episodes "
               f"(seeds from {meta['first_seed']:,}): mean [95% BCa bootstrap CI].")
    return caption + "\n\n" + _table(["A"] + presets, rows)


PAIRED_MIDRANGE = {
    "`midrange-oracle-assign` (the midrange tracker itself)": "s5_midrange_tracker",
    "executors: clone the midrange tracker + PPO 30k": "s5_exec_mid_cov0",
    "the same with `--cover-bonus 10`": "s5_exec_mid_cov10",
    "executors: clone the mean tracker + PPO 30k with `--cover-bonus 1`": "s5_exec_cov1"}
PAIRED_CLONE = {
    "clone the tracker (20k demos, 20 epochs) + PPO 130k, lr 3e-4": "exec_bc_lr3e-4_vs_scripted",
    "the same, PPO lr 1e-4": "exec_bc_lr1e-4_vs_scripted",
    "clone the tracker (20k demos, 100 epochs) + PPO 30k": "exec_bc100_vs_scripted",
    "clone (100 epochs) + PPO 60k, `--alpha 0.8`": "s4_alpha08",
    "clone (100 epochs) + PPO 30k, `--alpha 0.8`": "s4_alpha08_30k"}


# ---------------------------------------------------------------- benchmarks

COPIES = 8  # the copies of the batched rows (scripts/bench.py)


def bench_table(rel: str) -> str:
    """A markdown table of one ``scripts/bench.py --json`` result (env, threads or train)."""
    res = {k: v for k, v in _read(rel).items() if not k.startswith("_")}  # "_threads": settings
    first = next(iter(next(iter(res.values())).values()))
    if "ratio" in first:
        head = ["environment", "preset", "env steps/s", "floor steps/s",
                "ratio (env time / floor time)"]
        iqr = "ratio_iqr" in first
        head += ["IQR of the pairs' ratios"] if iqr else []
        rows = [[name, p, f"{r['steps_per_s']:.0f}", f"{r['floor_steps_per_s']:.0f}",
                 f"{r['ratio']:.2f}"] + (["{:.2f}-{:.2f}".format(*r["ratio_iqr"])] if iqr else [])
                for name, rs in res.items() for p, r in rs.items()]
    elif "serial_us_per_step" in first:
        head = [f"physics of {COPIES} copies", "preset", "serial (us per step)",
                "helper thread + this one (us)", "speed-up"]
        rows = [[name, p, f"{r['serial_us_per_step']:.0f}", f"{r['threads_us_per_step']:.0f}",
                 f"{r['speedup']:.2f}"] for name, rs in res.items() for p, r in rs.items()]
    else:
        head = ["trainer", "copies stepped", "steps/s", "speed-up", "env stepping", "inference",
                "updates", "same curve"]
        rows = [[name, label, f"{r['steps_per_s']:.0f}", f"{r['speedup']:.2f}",
                 f"{r['env_share']:.0%}", f"{r['inference_share']:.0%}",
                 f"{r['updates_share']:.0%}", "yes" if r["same_curve"] else "NO"]
                for name, rs in res.items() for label, r in rs.items()]
    return _table(head, rows)


def sensing_table(rel: str = "results/bench_sensing_n6m6.json") -> str:
    res = _read(rel)
    rows = [[name, f"{r['steps_per_s']:,.0f}", f"{r['ratio_to_floor']:.2f}",
             f"{r['ratio_to_plain_env']:.2f}"] for name, r in res.items()]
    return _table(["MultiCameraEnv", "steps/s", "/ its floor", "/ plain env"], rows)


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
    "bench:env": lambda: bench_table("results/bench.json"),
    "bench:threads": lambda: bench_table("results/bench_threads.json"),
    "bench:train": lambda: bench_table("results/bench_train.json"),
    "bench:train-n6m6": lambda: bench_table("results/bench_train_n6m6.json"),
    "bench:sensing": sensing_table,
}



def time_table(sweep: str) -> str:
    """A sweep's recorded time: every training's own wall seconds from ``manifest.json``,
    grouped (the search with its trials' executors, the executors, each method's main runs),
    and every evaluation's from the evaluation JSON of each split (cached ones included)."""
    rel = f"results/{sweep}/manifest.json"
    runs = _get(_read(rel), ("runs",), rel)
    groups: dict[str, list[float]] = {}
    presets = set(Sweep(sweep).load()["results"])
    for r in runs:
        key, wall = r["key"], r.get("wall_s")
        if not isinstance(wall, (int, float)):
            raise TableError(f"{rel}: {key} has no recorded wall_s (not finished): finish the "
                             "sweep first")
        if key.startswith("search/"):
            group = "search on record (every trial, with the hierarchy's own executors)"
        elif "/executors/" in key:
            group = "executors (7 per training seed)"
        else:
            name = key.split("/", 1)[1].rsplit("_", 1)[0] if key.rsplit("_", 1)[-1] in presets \
                else key.split("/", 1)[1]
            group = {"coordinator": "Ours (HRL): coordinators",
                     "coordinator_bc": "HRL + imitation: coordinators"}.get(
                         name, NAMES.get(name, name))
        groups.setdefault(group, []).append(float(wall))
    rows = [[g, str(len(v)), f"{sum(v) / 3600:.2f}"] for g, v in groups.items()]
    total = sum(sum(v) for v in groups.values())
    rows.append(["**training, all**", str(sum(len(v) for v in groups.values())),
                 f"**{total / 3600:.2f}**"])
    for split, what in (("val", "validation"), ("eval", "development evaluation"),
                        ("test", "test")):
        files = sorted((ROOT / "results" / sweep / split).glob("*.json"))
        walls = [_get(_read(f"results/{sweep}/{split}/{f.name}"), ("wall_s",),
                      f"results/{sweep}/{split}/{f.name}") for f in files]
        if files:
            rows.append([f"evaluation: {what}", str(len(files)), f"{sum(walls) / 3600:.2f}"])
    earlier = sorted(p.name for p in (ROOT / "results" / sweep).glob("search_round*")
                     if p.is_dir())
    untimed = (" The trainings of the earlier search "
               + ("rounds" if len(earlier) > 1 else "round") + " in "
               + ", ".join(f"`results/{sweep}/{e}/`" for e in earlier)
               + " were not timed and are not in these figures.") if earlier else ""
    return (f"Recorded time of `sweeps/{sweep}.yaml`: each task's own wall time (one core each), "
            f"summed, from `manifest.json` and the evaluation files.{untimed}\n\n"
            + _table(["what", "runs", "core-hours"], rows))


def wall_table(rel: str) -> str:
    """One sweep invocation's wall time from its ``timing.json`` (`amot_mj.sweep.timing`): each
    phase's wall seconds, the recorded task time in it and the cores' utilisation."""
    d = _read(rel)
    wall, util = _get(d, ("wall_s",), rel), _get(d, ("utilisation",), rel)
    if not (isinstance(wall, dict) and isinstance(util, dict)):
        raise TableError(f"{rel}: wall_s and utilisation must be objects; rerun the sweep")
    cores = _get(d, ("cores",), rel)
    train_s, n_train, eval_s, n_eval, total = (_get(d, (k,), rel) for k in (
        "recorded_training_s", "trainings", "recorded_evaluation_s", "evaluations",
        "wall_total_s"))

    def pct(v):
        return "-" if v is None else f"{100 * v:.0f}%"

    def hms(s):
        return f"{int(s) // 3600}h {int(s) % 3600 // 60:02d}m {int(s) % 60:02d}s"

    rows = [["trainings", hms(wall.get("trainings", 0.0)),
             f"{train_s / 3600:.2f} ({n_train} runs)",
             pct(util.get("trainings"))],
            ["evaluation (Ray tasks)", hms(wall.get("evaluation", 0.0)),
             f"{eval_s / 3600:.2f} ({n_eval} files)",
             pct(util.get("evaluation"))],
            ["tables and figures (driver)", hms(wall.get("tables", 0.0)), "-", "-"],
            ["**all**", f"**{hms(total)}**", f"{(train_s + eval_s) / 3600:.2f}",
             f"**{pct(util.get('trainings_and_evaluation'))}**"]]
    return (f"Wall time of one uninterrupted invocation on {cores} cores (`{rel}`); utilisation "
            "is the recorded task time divided by wall time x cores.\n\n"
            + _table(["phase", "wall time", "recorded task time (core-h)", "utilisation"], rows))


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


if (ROOT / "results" / "table1" / "table1.json").is_file():  # once the parity sweep's report ran
    TABLES.update(parity_tables("table1"))
if (ROOT / "results" / "occluders_timed" / "timing.json").is_file():  # the timed cluster run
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


def pages(root: Path = ROOT) -> list[Path]:
    return [p for pattern in PAGES for p in sorted(root.glob(pattern))]


def used(root: Path = ROOT) -> set[str]:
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
            new = rewrite(text, str(page.relative_to(ROOT)))
            if new != text:
                stale.append(str(page.relative_to(ROOT)))
                if not check:
                    atomic_write_text(page, new)
    except TableError as err:
        print(f"error: {err}", file=sys.stderr)
        return 2
    verb = "differ from the JSON" if check else "rewritten"
    print(f"{len(stale)} page(s) {verb}" + (f": {', '.join(stale)}" if stale else ""))
    return 1 if check and stale else 0


if __name__ == "__main__":
    sys.exit(main())
