"""After a sweep: evaluate every training seed, tabulate over seeds, compare paired, plot.

* `evaluate_runs`: each (method, preset, training seed) on a split's seeds, and the untrained
  rows (Greedy, the scripted pair rule, the Oracle) once per preset, cached as JSON under
  ``<results>/test/`` (the test split, Table I), ``<results>/eval/`` (the development
  evaluation split) and ``<results>/val/`` (validation: what to ship); a finished file is never
  recomputed.
* `freeze_protocol`: before the test split is first evaluated, the sweep file's sha256 and the
  code's commit go to ``<results>/protocol.json``; the test split is never evaluated under
  another sweep file.
* `tables`: Table I as the mean +- std over training seeds of each seed's mean; rliable's mean
  and IQM over (seed, preset) runs with stratified-bootstrap CIs and the probability that Ours
  improves on each method (`amot_mj.stats`); the hierarchy minus each method per preset with a
  hierarchical bootstrap (seeds, then the shared episodes); the per-episode mean +- std (as the
  paper reports it).
* `figure`: the Fig. 5 analogue, a panel per preset, mean and band over training seeds; and the
  performance profile over the five presets.
"""

from __future__ import annotations

import csv
import shutil
from pathlib import Path

import numpy as np

from amot_mj.io import atomic_write_json, atomic_write_text, read_json
from amot_mj.metrics import REGISTRY, episode_metrics
from amot_mj.policies.diagnostic import DIAGNOSTICS, SCRIPTED

NAMES = {"greedy": "Greedy", "maddpg": "MADDPG", "mappo": "MAPPO", "hrl": "Ours (HRL)",
         "scripted": "Scripted (pair rule + midrange)", "mappo_bc": "MAPPO + imitation",
         "hrl_bc": "HRL + imitation (variant)", "oracle": "Oracle (ceiling)",
         "hrl-oracle-assign": "Oracle assignment + trained executors",
         "scripted-oracle-assign": "Oracle assignment + scripted tracker",
         "midrange-oracle-assign": "Oracle assignment + midrange tracker",
         "scripted-pair-assign": "best-angle pair rule + scripted tracker"}
ORDER = ("greedy", "scripted", "maddpg", "mappo", "mappo_bc", "hrl", "hrl_bc", "oracle")
# Diagnostic rows (`amot_mj.policies.diagnostic.DIAGNOSTICS`): where a remaining gap of the
# hierarchy lies. hrl-oracle-assign runs each training seed's executors; the scripted ones need
# no training.
UNTRAINED = ("greedy", "scripted", "oracle", *SCRIPTED)
SPLIT_DIRS = {"test": "test", "evaluation": "eval", "validation": "val"}
RUN_NAMES = {"hrl": "coordinator_{p}", "hrl_bc": "coordinator_bc_{p}",
             "hrl-oracle-assign": "executors"}


def run_folder(runs_root: Path, method: str, preset: str, seed: int) -> Path:
    """The run folder of ``method`` on ``preset`` for training seed ``seed`` under ``runs_root``:
    ``seed<seed>/<run name>``."""
    name = RUN_NAMES.get(method, method + "_{p}").format(p=preset)
    return Path(runs_root) / f"seed{seed}" / name


def _keys(method: str, preset: str, seeds) -> list[tuple]:
    return [(method, preset, None)] if method in UNTRAINED else [(method, preset, s) for s in seeds]


def _item(runs, spec: dict, method: str, preset: str, seed, n: int, split: str,
          episode_steps) -> dict:
    """What an evaluation task needs: the method, its settings, and where its run folder
    (and a coordinator's executors) live."""
    item = {"method": "hrl" if method == "hrl_bc" else method, "preset": preset, "episodes": n,
            "split": split, "episode_steps": episode_steps, "run": None, "executors": None}
    if seed is None:
        return item
    if runs.direct:
        item["run"] = str(run_folder(runs.local / spec["name"], method, preset, seed))
        return item
    rel = run_folder(Path(spec["name"]), method, preset, seed)
    item["run"] = rel.as_posix()
    if method in ("hrl", "hrl_bc"):
        item["executors"] = (rel.parent / "executors").as_posix()
    return item


def evaluate_runs(spec: dict, runs_dir, results_dir, episodes: int, val_episodes: int = 10,
                  progress: bool = False, log=print, episode_steps: int | None = None,
                  split: str = "evaluation", also: tuple[str, ...] = ()) -> dict:
    """Evaluation JSON per (method, preset, seed) on ``split`` ('test' or 'evaluation'), and the
    validation scores of the trained runs; returns {(method, preset, seed): result on split}.

    Every evaluation not yet on file runs as a Ray task of one CPU (`amot_mj.cluster`), those
    of the splits ``also`` in the same batch; ``runs_dir`` is a local folder or a
    `amot_mj.cluster.Runs` (a storage URI)."""
    from amot_mj.cluster import Runs, evaluate_all

    runs = Runs.coerce(runs_dir)
    res = Path(results_dir)
    diagnostics = DIAGNOSTICS if "hrl" in spec["methods"] else ()
    cells = [k for p in spec["presets"]
             for m in (*spec["methods"], "greedy", "scripted", "oracle", *diagnostics)
             for k in _keys(m, p, spec["seeds"])]
    wanted, todo = [], []
    for main in (split, *[a for a in also if a != split]):
        for method, preset, seed in cells:
            tag = f"{method}_{preset}" + ("" if seed is None else f"_seed{seed}")
            for sp, n in ((main, episodes), ("validation", val_episodes)):
                if sp == "validation" and (seed is None or method in DIAGNOSTICS):
                    continue  # validation scores choose what to ship: trained methods only
                if sp == "test" and method in DIAGNOSTICS:
                    continue  # the diagnostics explain the development evaluation
                f = res / SPLIT_DIRS[sp] / f"{tag}.json"
                if main == split:
                    wanted.append(((method, preset, seed), sp, f))
                if any(t[0] == f for t in todo):
                    continue
                if not (f.is_file() and read_json(f, "evaluation", ("episodes",))["episodes"]
                        == n):
                    log(f"  evaluating {tag} on {n} {sp} episodes")
                    todo.append((f, _item(runs, spec, method, preset, seed, n, sp,
                                          episode_steps)))
    for (f, _), r in zip(todo, evaluate_all([i for _, i in todo], runs, log),
                         strict=True):
        atomic_write_json(f, r)
    out = {}
    for key, sp, f in wanted:
        if sp == split:
            out[key] = read_json(f, "evaluation", ("per_episode",))
    return out


def freeze_protocol(sweep_file, results_dir) -> dict:
    """Write (or check) ``<results>/protocol.json``: the sweep file's sha256 and the code's commit,
    before the test split is first evaluated. A second report under another sweep file is
    refused: the test split is evaluated once per frozen protocol."""
    import datetime
    import hashlib
    import subprocess

    digest = hashlib.sha256(Path(sweep_file).read_bytes()).hexdigest()
    f = Path(results_dir) / "protocol.json"
    if f.is_file():
        rec = read_json(f, "frozen protocol", ("sweep_sha256",))
        if rec["sweep_sha256"] != digest:
            from amot_mj.errors import ConfigError

            raise ConfigError(f"{f} froze another sweep file (sha256 {rec['sweep_sha256'][:12]}, "
                              f"now {digest[:12]}): the test split was already evaluated under "
                              "that protocol; restore the frozen sweep file, or report to a new "
                              "--results folder with a new sweep name")
        return rec

    def git(*args):
        try:
            return subprocess.run(["git", *args], capture_output=True, text=True, timeout=30,
                                  cwd=Path(__file__).resolve().parents[1]).stdout.strip()
        except (OSError, subprocess.SubprocessError):
            return ""

    rec = {"sweep_file": str(sweep_file), "sweep_sha256": digest, "report_commit": git(
        "rev-parse", "HEAD"), "uncommitted_changes": bool(git("status", "--porcelain", "amot_mj")),
        "frozen_at": datetime.datetime.now(datetime.timezone.utc).isoformat(timespec="seconds")}
    atomic_write_json(f, rec)
    return rec


def copy_progress(spec: dict, runs_dir, results_dir) -> int:
    """Each run's progress.csv, summary.json, config.json and init.json (search trials too) under
    ``<results>/progress/``, so the tables' and figure's inputs are kept in git and the figure is
    redrawn without runs/ (from a storage URI: downloaded). Returns the number of files copied."""
    import fnmatch

    from amot_mj.cluster import Runs

    runs = Runs.coerce(runs_dir)
    patterns = ("progress.csv", "summary.json", "config.json", "init.json")
    n = 0
    if runs.direct:
        runs_root = runs.local / spec["name"]
        for pattern in patterns:
            for top in ("seed*", "search"):
                for src in runs_root.glob(f"{top}/**/{pattern}"):
                    dst = Path(results_dir) / "progress" / src.relative_to(runs_root)
                    dst.parent.mkdir(parents=True, exist_ok=True)
                    shutil.copyfile(src, dst)
                    n += 1
        return n
    from amot_mj.io import atomic_write_bytes

    store = runs.store()
    for f in store.files(spec["name"]):
        parts = f.split("/")[1:]
        if len(parts) >= 2 and parts[-1] in patterns and (
                fnmatch.fnmatch(parts[0], "seed*") or parts[0] == "search"):
            atomic_write_bytes(Path(results_dir) / "progress" / "/".join(parts),
                               store.read_bytes(f))
            n += 1
    return n


def paired_ci(diff: np.ndarray, confidence: float = 0.95) -> tuple[float, float, float]:
    """Mean of paired per-episode differences and its BCa bootstrap interval
    (``scipy.stats.bootstrap``, 10,000 resamples, fixed random state)."""
    from scipy.stats import bootstrap

    diff = np.asarray(diff, dtype=float)
    if np.ptp(diff) == 0.0:  # no spread: the interval is the point (BCa is undefined)
        return float(diff.mean()), float(diff.mean()), float(diff.mean())
    ci = bootstrap((diff,), np.mean, n_resamples=10_000, confidence_level=confidence,
                   method="BCa", random_state=0).confidence_interval
    return float(diff.mean()), float(ci.low), float(ci.high)


def _fmt(v: np.ndarray) -> str:
    return f"{v.mean():.2f} ± {v.std(ddof=1) if len(v) > 1 else 0.0:.2f}"


def tables(spec: dict, evals: dict, results_dir, shipped: dict | None = None,
           dev: dict | None = None, split: str = "evaluation") -> str:
    """Markdown of the tables (Table I over training seeds on ``split``; rliable's aggregates;
    the hierarchical-bootstrap paired differences; per episode; the diagnostic rows; with
    ``shipped`` = {(method, preset): seed}, the shipped policies; with ``dev``, the development
    evaluation split's Table I beside it); also written to <results>/table1.md and .json."""
    from amot_mj.stats import aggregates, hierarchical_paired

    presets, seeds = spec["presets"], spec["seeds"]
    methods = [m for m in ORDER if m in spec["methods"] or m in UNTRAINED[:3]]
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
    lines = [f"VDM2C %: mean ± std over {len(seeds)} training seeds of each seed's mean over "
             f"{n_ep} {where} episodes (the untrained rows have no training seed).", "", head]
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
    lines += ["", f"VDM2C %: per-episode mean ± std ({n_ep} episodes; trained methods averaged "
              "over training seeds episode by episode), as the paper reports it.", "", head]
    for p in presets:
        lines.append(f"| {p} | " + " | ".join(_fmt(episodes(m, p)) for m in methods) + " |")
    if dev:
        dmethods = [m for m in methods if all(k in dev for p in presets
                                              for k in _keys(m, p, seeds))]
        d_ep = dev[_keys(dmethods[0], presets[0], seeds)[0]]["episodes"]
        lines += ["", f"Development evaluation split (VDM2C %, mean ± std over training seeds, "
                  f"{d_ep} episodes): the split that was looked at while the recipes were "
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
                  f"seed's mean over {n_ep} evaluation episodes (detector "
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
        lines += _shipped_tables(spec, evals, shipped, methods, n_ep, summary)
    md = "\n".join(lines) + "\n"
    res = Path(results_dir)
    atomic_write_text(res / "table1.md", md)
    atomic_write_json(res / "table1.json", {"sweep": spec["name"], "seeds": seeds,
                                            "split": split, "episodes": n_ep, "results": summary,
                                            "mean_over_presets": means, "aggregates": agg})
    return md


def _shipped_tables(spec, evals, shipped, methods, n_ep, summary) -> list[str]:
    """The shipped policy of each trained (method, preset) is its best-validation training seed:
    their evaluation VDM2C, the shipped hierarchy minus each shipped method paired on the same
    episodes, and the shipped hierarchy's executors given the Oracle's assignment minus the
    scripted tracker given it."""
    presets = spec["presets"]

    def key(m, p):
        return (m, p, None) if m in UNTRAINED else (m, p, shipped[(m, p)])

    def per_episode(k):
        return 100 * np.asarray(evals[k]["per_episode"]["vdm2c"])

    lines = ["", f"Shipped policies (each trained method's best-validation training seed, "
             f"`shipped_seeds.json`): VDM2C % over {n_ep} evaluation episodes.", "",
             "| preset | " + " | ".join(NAMES[m] for m in methods) + " |",
             "|---|" + "---|" * len(methods)]
    ship = {}
    for p in presets:
        ship[p] = {m: float(evals[key(m, p)]["vdm2c"]["mean"]) for m in methods}
        lines.append(f"| {p} | " + " | ".join(f"{ship[p][m]:.2f}" for m in methods) + " |")
    lines.append("| mean | " + " | ".join(f"{np.mean([ship[p][m] for p in presets]):.2f}"
                                          for m in methods) + " |")
    if "hrl" not in spec["methods"]:
        return lines
    others = [m for m in methods if m != "hrl"]
    lines += ["", "Shipped Ours (HRL) minus each shipped method, paired on the same evaluation "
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
    if all(("hrl-oracle-assign", p, shipped[("hrl", p)]) in evals
           and ("scripted-oracle-assign", p, None) in evals for p in presets):
        lines += ["", "Given the Oracle's assignment: the shipped hierarchy's executors minus the "
                  "scripted tracker, paired on the same evaluation episodes: mean [95% BCa "
                  "bootstrap CI].", "", "| preset | trained executors | scripted tracker | "
                  "difference |", "|---|---|---|---|"]
        for p in presets:
            a = per_episode(("hrl-oracle-assign", p, shipped[("hrl", p)]))
            b = per_episode(("scripted-oracle-assign", p, None))
            d = paired_ci(a - b)
            summary[p]["shipped_executors_minus_scripted"] = list(d)
            lines.append(f"| {p} | {a.mean():.2f} | {b.mean():.2f} | "
                         f"{d[0]:+.2f} [{d[1]:+.2f}, {d[2]:+.2f}] |")
    return lines


def _env_steps(summary: Path) -> int:
    """A run's environment control steps (demonstrations included) from its summary.json."""
    d = read_json(summary, "run summary", ("num_timesteps",))
    return int(d.get("env_steps", d["num_timesteps"]))


def _read_curve(path: Path):
    with open(path, newline="") as f:
        rows = list(csv.DictReader(f))
    return (np.array([float(r["env_steps"]) for r in rows]),
            np.array([float(r["episode_vdm2c"]) for r in rows]))


def figure(spec: dict, results_dir, out=None, points: int = 60) -> Path:
    """Training episode VDM2C vs environment control steps, a panel per preset, mean and band
    (min..max) over training seeds; the hierarchy's x starts after its executors' steps."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from matplotlib.ticker import FuncFormatter

    res = Path(results_dir)
    presets = spec["presets"]
    fig, axes = plt.subplots(1, len(presets), figsize=(4 * len(presets), 3.4), squeeze=False)
    for ax, p in zip(axes[0], presets, strict=True):
        for m in [m for m in ORDER if m in spec["methods"]]:
            curves = []
            for s in spec["seeds"]:
                name = RUN_NAMES.get(m, m + "_{p}").format(p=p)
                f = res / "progress" / f"seed{s}" / name / "progress.csv"
                if not f.is_file():
                    continue
                x, y = _read_curve(f)
                if m in RUN_NAMES:  # after the executors' steps (demonstrations too), in full
                    x = x + sum(_env_steps(e) for e in (res / "progress" / f"seed{s}" /
                                                        "executors").glob("k*/summary.json"))
                    summ = f.with_name("summary.json")
                    if summ.is_file():  # imitation's demonstrations come before PPO
                        x = x + read_json(summ, "run summary").get("bc_env_steps", 0)
                curves.append((x, y))
            if not curves:
                continue
            lo = max(c[0][0] for c in curves if len(c[0]))
            hi = min(c[0][-1] for c in curves if len(c[0]))
            grid = np.linspace(lo, hi, points)
            ys = np.array([np.interp(grid, x, _smooth(y)) for x, y in curves])
            ax.plot(grid, 100 * ys.mean(0), label=NAMES[m])
            ax.fill_between(grid, 100 * ys.min(0), 100 * ys.max(0), alpha=0.2)
        ax.set(title=p, xlabel="environment control steps", ylabel="training episode VDM2C (%)")
        ax.xaxis.set_major_formatter(FuncFormatter(lambda x, _: f"{x / 1000:.0f}k"))
        ax.grid(alpha=0.3)
    axes[0][0].legend(fontsize=8)
    fig.tight_layout()
    out = Path(out) if out else res / "fig5.png"
    out.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(out, dpi=110)
    plt.close(fig)
    return out


def figure_vdm2c_rmse(results: list[dict], out) -> Path:
    """VDM2C (x) against the reconstruction RMSE (y), one point per (method, preset): the mean
    over the given evaluation results (training seeds averaged), coloured by method."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    cells: dict[tuple[str, str], list[dict]] = {}
    for r in results:
        if "rmse" in r:
            cells.setdefault((r["method"], r["preset"]), []).append(r)
    if not cells:
        raise ValueError("no evaluation result has a reconstruction RMSE (made with detector "
                         "'none', or before the reconstruction existed): evaluate again")
    fig, ax = plt.subplots(figsize=(6.4, 4.4))
    methods = sorted({m for m, _ in cells}, key=lambda m: ORDER.index(m) if m in ORDER else 99)
    for k, method in enumerate(methods):
        pts = [(np.mean([r["vdm2c"]["mean"] for r in rs]), np.mean([r["rmse"]["mean"] for r in rs]),
                p) for (m, p), rs in sorted(cells.items()) if m == method]
        x, y, names = zip(*pts, strict=True)
        ax.scatter(x, y, label=NAMES.get(method, method), color=f"C{k}")
        for xi, yi, name in pts:
            ax.annotate(name, (xi, yi), fontsize=7, xytext=(3, 2), textcoords="offset points")
    ax.set(xlabel="VDM2C (%)", ylabel="reconstruction RMSE (m)",
           title="VDM2C against the measured reconstruction error")
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8)
    fig.tight_layout()
    out = Path(out)
    out.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(out, dpi=110)
    plt.close(fig)
    return out


def _smooth(y: np.ndarray, k: int = 20) -> np.ndarray:
    if len(y) < k:
        return y
    c = np.cumsum(np.insert(y, 0, 0.0))
    return np.concatenate([c[1:k] / np.arange(1, k), (c[k:] - c[:-k]) / k])


def best_seeds(spec: dict, results_dir) -> dict:
    """{(method, preset): training seed with the best validation VDM2C} (never evaluation)."""
    res = Path(results_dir)
    out = {}
    for p in spec["presets"]:
        for m in spec["methods"]:
            scores = {s: read_json(res / "val" / f"{m}_{p}_seed{s}.json", "validation",
                                   ("vdm2c",))["vdm2c"]["mean"] for s in spec["seeds"]}
            out[(m, p)] = max(scores, key=lambda s: (scores[s], -s))
    return out


def report(spec: dict, runs_dir, results_dir, log=print, sweep_file=None,
           split: str = "test") -> str:
    """Evaluate, tabulate, plot and choose the seeds to ship, as the sweep's ``evaluate`` section
    says (``episodes``, default 50; ``val_episodes``, default 10; ``episode_steps``).

    ``split="test"`` (the default): the protocol is frozen first (`freeze_protocol`, which
    needs ``sweep_file``), the development evaluation split is evaluated (with the diagnostic
    rows), then the test split once; Table I, the statistics, the marl-eval export and the
    performance profile come from the test split. ``split="evaluation"``: the development split
    only (no test evaluation)."""
    ev = spec.get("evaluate", {})
    n, n_val = int(ev.get("episodes", 50)), int(ev.get("val_episodes", 10))
    res = Path(results_dir)
    if split not in ("test", "evaluation"):
        raise ValueError(f"split={split!r} is not 'test' or 'evaluation'")
    if split == "test":
        if sweep_file is None:
            raise ValueError("a test-split report freezes the protocol: pass sweep_file")
        freeze_protocol(sweep_file, res)
    dev = evaluate_runs(spec, runs_dir, res, n, n_val, log=log,
                        episode_steps=ev.get("episode_steps"), split="evaluation",
                        also=("test",) if split == "test" else ())  # one batch of tasks
    evals = dev if split == "evaluation" else evaluate_runs(
        spec, runs_dir, res, n, n_val, log=log, episode_steps=ev.get("episode_steps"),
        split="test")
    copy_progress(spec, runs_dir, res)
    chosen = best_seeds(spec, res)
    atomic_write_json(res / "shipped_seeds.json",
                      {f"{m}/{p}": s for (m, p), s in chosen.items()})
    md = tables(spec, evals, res, shipped=chosen, dev=dev if split == "test" else None,
                split=split)
    figure(spec, res)
    main = {k: r for k, r in evals.items() if k[0] not in DIAGNOSTICS}
    if all("rmse" in r for r in main.values()):
        figure_vdm2c_rmse(list(main.values()), res / "vdm2c_vs_rmse.png")
    from amot_mj.stats import marl_eval_json, performance_profile_figure

    steps = {}
    for (m, p, s) in main:
        summ = None if s is None else run_folder(res / "progress", m, p, s) / "summary.json"
        if summ is not None and summ.is_file():
            steps[(m, p, s)] = _env_steps(summ)
    atomic_write_json(res / "marl_eval.json", marl_eval_json(main, steps=steps))
    if "hrl" in spec["methods"] and len(spec["presets"]) > 1:
        scores = {m: np.array([[main[k]["vdm2c"]["mean"] for k in _keys(m, p, spec["seeds"])]
                                     for p in spec["presets"]]).T
                  for m in ORDER if all(k in main for p in spec["presets"]
                                        for k in _keys(m, p, spec["seeds"]))}
        performance_profile_figure(scores, NAMES, res / "profile.png",
                                   f"Performance profile over {len(spec['presets'])} presets "
                                   f"({split} split)")
    return md
