"""The report's figures: the training curves (`figure`, the Fig. 5 analogue) and VDM2C
against the reconstruction RMSE (`figure_vdm2c_rmse`)."""

from __future__ import annotations

import csv
from pathlib import Path

import numpy as np

from amot_mj.io import read_json
from amot_mj.report.evaluation import _env_steps
from amot_mj.report.names import NAMES, ORDER, RUN_NAMES, run_folder
from amot_mj.sweep.schema import SweepSpec


def _read_curve(path: Path):
    with open(path, newline="") as f:
        rows = list(csv.DictReader(f))
    return (np.array([float(r["env_steps"]) for r in rows]),
            np.array([float(r["episode_vdm2c"]) for r in rows]))


def figure(spec: SweepSpec, results_dir, out=None, points: int = 60) -> Path:
    """Training episode VDM2C vs environment control steps, a panel per preset, mean and band
    (min..max) over training seeds; the hierarchy's x starts after its executors' steps."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from matplotlib.ticker import FuncFormatter

    res = Path(results_dir)
    presets = spec.presets
    fig, axes = plt.subplots(1, len(presets), figsize=(4 * len(presets), 3.4), squeeze=False)
    for ax, p in zip(axes[0], presets, strict=True):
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
