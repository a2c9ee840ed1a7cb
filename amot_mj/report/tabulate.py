"""The report's tables: Table I over training seeds, rliable's aggregates, the paired
differences, the diagnostic rows and the shipped policies (`tables`), and the paired BCa
interval (`paired_ci`)."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from amot_mj.io import atomic_write_json, atomic_write_text
from amot_mj.metrics import REGISTRY, episode_metrics
from amot_mj.policies.diagnostic import DIAGNOSTICS
from amot_mj.report.names import NAMES, ORDER, UNTRAINED, _keys
from amot_mj.sweep.schema import SweepSpec
from amot_mj.text import plural


def paired_ci(diff: np.ndarray, confidence: float = 0.95) -> tuple[float, float, float]:
    """Mean of paired per-episode differences and its BCa bootstrap interval
    (``scipy.stats.bootstrap``, 10,000 resamples, fixed random state).

    Args:
        diff: (episodes,) differences, one per shared episode.
        confidence: The interval's confidence level.

    Returns:
        (mean, low, high); all three the mean where the differences have no spread (BCa is
        undefined there).

    Raises:
        MissingExtraError: scipy (the ``cluster`` extra) is not installed.
    """
    from amot_mj.extras import import_extra

    bootstrap = import_extra("scipy.stats", "cluster", "the paired bootstrap interval").bootstrap

    diff = np.asarray(diff, dtype=float)
    if np.ptp(diff) == 0.0:  # no spread: the interval is the point (BCa is undefined)
        return float(diff.mean()), float(diff.mean()), float(diff.mean())
    ci = bootstrap((diff,), np.mean, n_resamples=10_000, confidence_level=confidence,
                   method="BCa", random_state=0).confidence_interval
    return float(diff.mean()), float(ci.low), float(ci.high)


def _fmt(v: np.ndarray) -> str:
    return f"{v.mean():.2f} ± {v.std(ddof=1) if len(v) > 1 else 0.0:.2f}"


def tables(spec: SweepSpec, evals: dict, results_dir, shipped: dict | None = None,
           dev: dict | None = None, split: str = "evaluation") -> str:
    """Markdown of the tables (Table I over training seeds on ``split``; rliable's aggregates;
    the hierarchical-bootstrap paired differences; per episode; the diagnostic rows; the
    shipped policies; the development evaluation split's Table I beside it); also written to
    <results>/table1.md and .json.

    Args:
        spec: The sweep.
        evals: {(method, preset, training seed or None): evaluation result} on ``split``, as
            `amot_mj.report.evaluate_runs` returns them; a method lacking a cell is left out.
        results_dir: The sweep's results folder, where ``table1.md`` and ``table1.json`` go.
        shipped: {(method, preset): training seed} (what `amot_mj.report.best_seeds`
            returns): adds the shipped policies' tables; None: none.
        dev: The development evaluation split's results, in the form of ``evals``: adds its
            Table I, and the diagnostic rows are read from it; None: both come from
            ``evals``.
        split: The split ``evals`` are on, as the text names it (``"test"``,
            ``"evaluation"``).

    Returns:
        The tables as Markdown (what ``table1.md`` holds).
    """
    from amot_mj.stats import aggregates, hierarchical_paired

    presets, seeds = spec.presets, spec.seeds
    methods = [m for m in ORDER if m in spec.methods or m in UNTRAINED[:3]]
    methods = [m for m in methods if all(k in evals for p in presets for k in _keys(m, p, seeds))]

    def seed_means(m, p, ev=evals):
        return np.array([ev[k]["vdm2c"]["mean"] for k in _keys(m, p, seeds)])

    def per_seed(m, p):
        """(seeds, episodes) per-episode VDM2C x100 of each training seed."""
        return 100 * np.array([evals[k]["per_episode"]["vdm2c"] for k in _keys(m, p, seeds)])

    def episodes(m, p):
        """(episodes,) per-episode VDM2C x100, averaged over training seeds."""
        return per_seed(m, p).mean(axis=0)

    n_ep = evals[_keys(methods[0], presets[0], seeds)[0]]["episodes"]
    where = {"test": "test", "evaluation": "development evaluation"}.get(split, split)
    head = "| preset | " + " | ".join(NAMES[m] for m in methods) + " |\n|---|" + "---|" * len(
        methods)
    lines = [f"VDM2C %: mean ± std over {plural(len(seeds), 'training seed')} of each "
             f"seed's mean over {plural(n_ep, f'{where} episode')} (the untrained rows have no training seed).", "", head]
    summary = {}
    for p in presets:
        row = []
        for m in methods:
            v = seed_means(m, p)
            summary.setdefault(p, {})[m] = {"seed_means": v.tolist(), "mean": float(v.mean())}
            row.append(_fmt(v))
        lines.append(f"| {p} | " + " | ".join(row) + " |")
    means = {m: float(np.mean([summary[p][m]["mean"] for p in presets])) for m in methods}
    lines.append("| mean | " + " | ".join(f"{means[m]:.2f}" for m in methods) + " |")
    agg = {}
    if "hrl" in methods and len(presets) > 1:
        scores = {m: np.array([seed_means(m, p) for p in presets]).T for m in methods}
        agg = aggregates(scores, reference="hrl")
        lines += ["", "Over the (training seed, preset) runs, rliable's stratified bootstrap "
                  "over training seeds (95% CIs): mean and IQM of VDM2C %, and the probability "
                  "that Ours (HRL) scores above each method on a preset.", "",
                  "| method | mean [95% CI] | IQM [95% CI] | P(Ours > method) [95% CI] |",
                  "|---|---|---|---|"]
        for m in methods:
            mean, iqm = agg[m]["mean"], agg[m]["iqm"]
            poi = agg.get("poi", {}).get(m)
            lines.append(f"| {NAMES[m]} | {mean[0]:.2f} [{mean[1]:.2f}, {mean[2]:.2f}] | "
                         f"{iqm[0]:.2f} [{iqm[1]:.2f}, {iqm[2]:.2f}] | "
                         + ("-" if poi is None else f"{poi[0]:.2f} [{poi[1]:.2f}, {poi[2]:.2f}]")
                         + " |")
    if "hrl" in methods:
        others = [m for m in methods if m != "hrl"]
        lines += ["", "Ours (HRL) minus each method: mean difference [95% CI] from a hierarchical "
                  "bootstrap (training seeds of each method resampled, then the shared "
                  f"{where} episodes; `amot_mj.stats.hierarchical_paired`, 10,000 resamples).",
                  "", "| preset | " + " | ".join(NAMES[m] for m in others) + " |",
                  "|---|" + "---|" * len(others)]
        for p in presets:
            row = []
            for m in others:
                mean, low, high = hierarchical_paired(per_seed("hrl", p), per_seed(m, p))
                summary[p].setdefault("paired", {})[m] = [mean, low, high]
                row.append(f"{mean:+.2f} [{low:+.2f}, {high:+.2f}]")
            lines.append(f"| {p} | " + " | ".join(row) + " |")
    lines += ["", f"VDM2C %: per-episode mean ± std ({plural(n_ep, 'episode')}; trained methods averaged "
              "over training seeds episode by episode), as the paper reports it.", "", head]
    for p in presets:
        lines.append(f"| {p} | " + " | ".join(_fmt(episodes(m, p)) for m in methods) + " |")
    if dev:
        dmethods = [m for m in methods if all(k in dev for p in presets
                                              for k in _keys(m, p, seeds))]
        d_ep = dev[_keys(dmethods[0], presets[0], seeds)[0]]["episodes"]
        lines += ["", f"Development evaluation split (VDM2C %, mean ± std over training seeds, "
                  f"{plural(d_ep, 'episode')}): the split that was looked at while the recipes were "
                  "developed; the test split above was evaluated once, after the sweep file was "
                  "frozen.", "",
                  "| preset | " + " | ".join(NAMES[m] for m in dmethods) + " |",
                  "|---|" + "---|" * len(dmethods)]
        for p in presets:
            row = [_fmt(seed_means(m, p, dev)) for m in dmethods]
            for m in dmethods:
                summary[p].setdefault("development", {})[m] = float(seed_means(m, p, dev).mean())
            lines.append(f"| {p} | " + " | ".join(row) + " |")
    recon = [k for k in episode_metrics()
             if all(k in r for r in evals.values())]  # evaluations made with a detector
    for k in recon:
        metric = REGISTRY[k]
        lines += ["", f"{metric.label} ({metric.unit}): mean ± std over training seeds of each "
                  f"seed's mean over {plural(n_ep, f'{where} episode')} (detector "
                  f"{next(iter(evals.values())).get('detector', {})}).", "", head]
        for p in presets:
            row = []
            for m in methods:
                v = np.array([evals[key][k]["mean"] for key in _keys(m, p, seeds)])
                summary[p].setdefault(k, {})[m] = {"seed_means": v.tolist(), "mean": float(v.mean())}
                row.append(f"{v.mean():{metric.fmt}} ± {v.std(ddof=1) if len(v) > 1 else 0.0:{metric.fmt}}")
            lines.append(f"| {p} | " + " | ".join(row) + " |")
    src = dev if dev else evals  # the diagnostics explain the development evaluation split
    diag = [m for m in DIAGNOSTICS if all(k in src for p in presets for k in _keys(m, p, seeds))]
    if diag:
        d_ep = src[_keys(diag[0], presets[0], seeds)[0]]["episodes"]
        lines += ["", f"Diagnostic rows (VDM2C %, {d_ep} development evaluation episodes; the trained "
                  "executors' row is mean ± std over training seeds, each seed's executors "
                  "given the Oracle's assignment): where a remaining gap lies.", "",
                  "| preset | " + " | ".join(NAMES[m] for m in diag) + " |",
                  "|---|" + "---|" * len(diag)]
        for p in presets:
            row = []
            for m in diag:
                v = seed_means(m, p, src)
                summary[p].setdefault("diagnostics", {})[m] = {"seed_means": v.tolist(),
                                                               "mean": float(v.mean())}
                row.append(_fmt(v))
            lines.append(f"| {p} | " + " | ".join(row) + " |")
    if shipped:
        lines += _shipped_tables(spec, evals, shipped, methods, n_ep, summary, src,
                                 where, "development evaluation" if dev else where)
    md = "\n".join(lines) + "\n"
    res = Path(results_dir)
    atomic_write_text(res / "table1.md", md)
    atomic_write_json(res / "table1.json", {"sweep": spec.name, "seeds": seeds,
                                            "split": split, "episodes": n_ep, "results": summary,
                                            "mean_over_presets": means, "aggregates": agg})
    return md


def _shipped_tables(spec: SweepSpec, evals, shipped, methods, n_ep, summary, diag=None,
                    where: str = "evaluation", diag_where: str = "evaluation") -> list[str]:
    """The shipped policy of each trained (method, preset) is its best-validation training seed:
    their evaluation VDM2C, the shipped hierarchy minus each shipped method paired on the same
    episodes, and the shipped hierarchy's executors given the Oracle's assignment minus the
    scripted tracker given it (on ``diag``, the split the diagnostic rows were evaluated on)."""
    diag = evals if diag is None else diag
    presets = spec.presets

    def key(m, p):
        return (m, p, None) if m in UNTRAINED else (m, p, shipped[(m, p)])

    def per_episode(k, ev=evals):
        return 100 * np.asarray(ev[k]["per_episode"]["vdm2c"])

    lines = ["", f"Shipped policies (each trained method's best-validation training seed, "
             f"`shipped_seeds.json`): VDM2C % over {plural(n_ep, f'{where} episode')}.", "",
             "| preset | " + " | ".join(NAMES[m] for m in methods) + " |",
             "|---|" + "---|" * len(methods)]
    ship = {}
    for p in presets:
        ship[p] = {m: float(evals[key(m, p)]["vdm2c"]["mean"]) for m in methods}
        lines.append(f"| {p} | " + " | ".join(f"{ship[p][m]:.2f}" for m in methods) + " |")
    lines.append("| mean | " + " | ".join(f"{np.mean([ship[p][m] for p in presets]):.2f}"
                                          for m in methods) + " |")
    if "hrl" not in spec.methods:
        return lines
    others = [m for m in methods if m != "hrl"]
    lines += ["", f"Shipped Ours (HRL) minus each shipped method, paired on the same {where} "
              "episodes: mean [95% BCa bootstrap CI].", "",
              "| preset | " + " | ".join(NAMES[m] for m in others) + " |",
              "|---|" + "---|" * len(others)]
    for p in presets:
        row = []
        for m in others:
            d = paired_ci(per_episode(key("hrl", p)) - per_episode(key(m, p)))
            summary[p].setdefault("shipped_paired", {})[m] = list(d)
            row.append(f"{d[0]:+.2f} [{d[1]:+.2f}, {d[2]:+.2f}]")
        lines.append(f"| {p} | " + " | ".join(row) + " |")
    for p in presets:
        summary[p]["shipped"] = ship[p]
    if all(("hrl-oracle-assign", p, shipped[("hrl", p)]) in diag
           and ("scripted-oracle-assign", p, None) in diag for p in presets):
        lines += ["", "Given the Oracle's assignment: the shipped hierarchy's executors minus the "
                  f"scripted tracker, paired on the same {diag_where} episodes: mean [95% BCa "
                  "bootstrap CI].", "", "| preset | trained executors | scripted tracker | "
                  "difference |", "|---|---|---|---|"]
        for p in presets:
            a = per_episode(("hrl-oracle-assign", p, shipped[("hrl", p)]), diag)
            b = per_episode(("scripted-oracle-assign", p, None), diag)
            d = paired_ci(a - b)
            summary[p]["shipped_executors_minus_scripted"] = list(d)
            lines.append(f"| {p} | {a.mean():.2f} | {b.mean():.2f} | "
                         f"{d[0]:+.2f} [{d[1]:+.2f}, {d[2]:+.2f}] |")
    return lines
