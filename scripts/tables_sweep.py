"""The Table I tables of any sweep (``results/<sweep>/table1.json``), for `scripts/docs_tables.py`."""

from __future__ import annotations

from dataclasses import dataclass

from tables_common import (
    METRICS,
    _ci,
    _columns,
    _get,
    _is_method,
    _mean_std,
    _read,
    _table,
)

from amot_mj.policies.names import NAMES, ORDER
from amot_mj.text import plural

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
        return (f"{what}: mean ± std over {plural(seeds, 'training seed')} of each seed's mean "
                f"over {plural(d.get('episodes', '?'), self.split(d) + ' episode')} (the untrained rows have no training "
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
                f"split: {every} of {plural(len(res), 'preset')}. A lead is a hierarchical-bootstrap 95% "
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
                f"{plural(d.get('episodes', '?'), self.split(d) + ' episode')}.\n\n"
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
