"""The report's figures: the training curves (`figure`, the Fig. 5 analogue), the performance
profile over Oracle-normalised scores (`profile`) and VDM2C against the reconstruction RMSE
(`figure_vdm2c_rmse`)."""

from __future__ import annotations

import csv
from pathlib import Path

import numpy as np

from amot_mj.io import read_json
from amot_mj.report.export import _env_steps
from amot_mj.report.names import NAMES, ORDER, RUN_NAMES, _keys, run_folder
from amot_mj.sweep.schema import SweepSpec
from amot_mj.text import plural


def _read_curve(path: Path):
    with open(path, newline="") as f:
        rows = list(csv.DictReader(f))
    return (np.array([float(r["env_steps"]) for r in rows]),
            np.array([float(r["episode_vdm2c"]) for r in rows]))


def figure(spec: SweepSpec, results_dir, out=None, points: int = 60, cols: int = 2) -> Path:
    """Draw the training curves: a grid of panels, one per preset.

    Each panel shows the training episode VDM2C against environment control steps, the mean
    and band (min..max) over training seeds; the hierarchy's x starts after its executors'
    steps. The panels fill ``cols`` columns, and the methods' legend takes the grid's first
    free cell (below the grid where no cell is free). Two columns at 110 dpi are about 1,000 px
    wide, so the docs' page (about 870 px of text) shows the ticks and labels near full size.

    Args:
        spec: The sweep whose presets, methods and seeds are drawn.
        results_dir: The sweep's results folder; the curves are read from its ``progress/``.
        out: The PNG to write (default ``<results_dir>/fig5.png``).
        points: Points of each curve after interpolation onto a common x.
        cols: Panels per row.

    Returns:
        The path of the PNG written.
    """
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from matplotlib.ticker import FuncFormatter

    res = Path(results_dir)
    presets = spec.presets
    cols = max(1, min(cols, len(presets)))
    rows = -(-len(presets) // cols)
    full = len(presets) == rows * cols  # no free cell: the legend goes below the grid
    fig, axes = plt.subplots(rows, cols, figsize=(4.6 * cols, 3.4 * rows + 0.9 * full),
                             squeeze=False)
    cells = list(axes.flat)
    for ax, p in zip(cells, presets, strict=False):
        for m in [m for m in ORDER if m in spec.methods]:
            curves = []
            for s in spec.seeds:
                f = run_folder(res / "progress", m, p, s) / "progress.csv"
                if not f.is_file():
                    continue
                x, y = _read_curve(f)
                if m in RUN_NAMES:  # after the executors' steps (demonstrations too), in full
                    executors = run_folder(res / "progress", "hrl-oracle-assign", p, s)
                    x = x + sum(_env_steps(e) for e in executors.glob("k*/summary.json"))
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
        ax.set_title(p, fontsize=12)
        ax.set_xlabel("environment control steps", fontsize=10)
        ax.set_ylabel("training episode VDM2C (%)", fontsize=10)
        ax.tick_params(labelsize=9)
        ax.xaxis.set_major_formatter(FuncFormatter(lambda x, _: f"{x / 1000:.0f}k"))
        ax.grid(alpha=0.3)
    free = cells[len(presets):]
    for ax in free:
        ax.axis("off")
    legend = {}  # every method drawn in any panel, in the order first drawn
    for ax in cells[:len(presets)]:
        for h, label in zip(*ax.get_legend_handles_labels(), strict=True):
            legend.setdefault(label, h)
    title = "method (mean, min..max over training seeds)"
    if free:
        free[0].legend(list(legend.values()), list(legend), loc="center", fontsize=11,
                       frameon=False, title=title, title_fontsize=10)
        fig.tight_layout()
    else:
        fig.legend(list(legend.values()), list(legend), loc="lower center", fontsize=10,
                   frameon=False, title=title, title_fontsize=10, ncol=min(len(legend), 2 * cols))
        fig.tight_layout(rect=(0, 0.9 / fig.get_figheight(), 1, 1))
    out = Path(out) if out else res / "fig5.png"
    out.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(out, dpi=110)
    plt.close(fig)
    return out


def profile(spec: SweepSpec, evals: dict, out, split: str) -> Path | None:
    """Draw the performance profile over Oracle-normalised scores.

    A run's score on a preset is its mean VDM2C divided by the Oracle's on that preset (1 is
    the ceiling), so that presets of different difficulty share one scale. The Oracle itself,
    always 1, is not drawn.

    Args:
        spec: The sweep whose presets, seeds and methods are drawn.
        evals: {(method, preset, training seed or None): evaluation result}, as
            `evaluate_runs` returns them.
        out: The PNG to write.
        split: The split the evaluations are on, for the title.

    Returns:
        ``out``, or None where there is nothing to profile (one preset, no hierarchy, or no
        Oracle evaluation on some preset).
    """
    from amot_mj.stats import performance_profile_figure

    def mean(k):
        return evals[k]["vdm2c"]["mean"]

    if "hrl" not in spec.methods or len(spec.presets) < 2 or not all(
            ("oracle", p, None) in evals for p in spec.presets):
        return None
    ceiling = np.array([mean(("oracle", p, None)) for p in spec.presets])
    scores = {m: np.array([[mean(k) for k in _keys(m, p, spec.seeds)]
                           for p in spec.presets]).T / ceiling
              for m in ORDER if m != "oracle" and all(
                  k in evals for p in spec.presets for k in _keys(m, p, spec.seeds))}
    return performance_profile_figure(
        scores, NAMES, out, f"Performance profile over {plural(len(spec.presets), 'preset')} ({split} "
        "split)\nscore: VDM2C / the Oracle's VDM2C on the same preset",
        label="Oracle-normalised VDM2C")


def figure_vdm2c_rmse(results: list[dict], out) -> Path:
    """VDM2C (x) against the reconstruction RMSE (y), one point per (method, preset): the mean
    over the given evaluation results (training seeds averaged), coloured by method.

    Args:
        results: Evaluation results (each with ``method``, ``preset``, ``vdm2c`` and, to be
            drawn, ``rmse``); those without ``rmse`` are left out.
        out: The PNG to write.

    Returns:
        The path of the PNG written.

    Raises:
        ValueError: No result has a reconstruction RMSE.
    """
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
