"""Draw a run folder's learning curves to a PNG: the training episodes' reward and VDM2C against
environment control steps (``progress.csv``, smoothed), and its validations (``validation.csv``
or the best one, ``best/metrics.json``). An executors folder (``k1/``, ``k2/``, ...) draws one
line per run in it."""

from __future__ import annotations

import sys
from dataclasses import dataclass
from pathlib import Path
from typing import ClassVar

from amot_mj.cli import arg, check_out, check_range, parse, run_main
from amot_mj.text import plural


@dataclass
class Args:
    """Plot a run's learning curves (progress.csv, validation) to a PNG."""

    EXAMPLES: ClassVar[tuple[str, ...]] = (
        "amot-mj plot runs/mappo_n4m5",
        "amot-mj plot runs/coordinator_n4m5 --out results/coordinator_n4m5.png --smooth 50",
        "amot-mj plot runs/executors_n4m5",)

    run: str = arg(help="a run folder (it holds progress.csv), or a folder of runs such as "
                   "the executors' k1/ k2/ ...", positional=True, path=True)
    out: str | None = arg(None, "output PNG (default: <run>/curves.png)", path=True)
    smooth: int = arg(20, "rolling mean over this many training episodes")


def runs_in(folder: Path) -> list[Path]:
    """The runs a folder plots: itself when it holds ``progress.csv``, else its subfolders that
    do; UsageError naming the problem and the fix when there are none."""
    from amot_mj.errors import UsageError

    hint = ("give a run folder written by amot-mj train-marl, train-executor or "
            "train-coordinator (runs/<name>/)")
    if not folder.exists():
        raise UsageError(f"run folder {folder} does not exist; {hint}")
    if not folder.is_dir():
        raise UsageError(f"{folder} is a file, not a run folder; {hint}")
    if (folder / "progress.csv").is_file():
        return [folder]
    runs = sorted(p for p in folder.iterdir() if (p / "progress.csv").is_file())
    if not runs:
        raise UsageError(f"{folder} holds no progress.csv (nor do its subfolders): it is not a "
                         f"run folder, or its training has not started; {hint}")
    return runs


def main(argv=None) -> int:
    """Run ``amot-mj plot`` with ``argv`` (default: the command line)."""
    a = parse(Args, argv)
    from amot_mj.errors import UsageError
    from amot_mj.runtime.curves import read_progress, read_validation, rolling

    folder = Path(a.run)
    runs = runs_in(folder)
    out = Path(a.out) if a.out else folder / "curves.png"
    check_out("out", str(out), (".png",))
    check_range("smooth", a.smooth, 1, 10 ** 6)
    curves = [(run, read_progress(run), read_validation(run)) for run in runs]
    if all(p is None for _, p, _ in curves):
        raise UsageError(f"{plural(len(runs), 'progress log')} in {folder} but no training "
                         "episode has ended yet; plot again once the training has run longer")
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, (ax_r, ax_v) = plt.subplots(1, 2, figsize=(11, 4))
    episodes = 0
    for i, (run, progress, validation) in enumerate(curves):
        colour = f"C{i % 10}"
        label = run.name if len(runs) > 1 else None
        if progress is not None:
            x, reward, vdm2c = progress
            episodes += len(x)
            for ax, y in ((ax_r, reward), (ax_v, 100 * vdm2c)):
                ax.plot(x, y, c=colour, alpha=0.2, lw=0.8)
                ax.plot(x, rolling(y, a.smooth), c=colour, lw=1.8,
                        label=label or f"training episodes (mean of {a.smooth})")
        if validation is not None:
            vx, vy = validation
            ax_v.plot(vx, 100 * vy, c=colour if label else "k", ls="--", marker="o", ms=4,
                      label=f"{label} validation" if label else "validation")
    name = folder.resolve().name
    ax_r.set(xlabel="environment control steps", ylabel="training episode reward",
             title=f"{name}: reward")
    ax_v.set(xlabel="environment control steps", ylabel="VDM2C (%)", title=f"{name}: VDM2C")
    for ax in (ax_r, ax_v):
        ax.grid(alpha=0.3)
        ax.legend(fontsize=8)
    fig.tight_layout()
    out.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(out, dpi=110)
    plt.close(fig)
    print(f"wrote {out} ({plural(len(runs), 'run')}, {plural(episodes, 'training episode')})")
    return 0


if __name__ == "__main__":
    sys.exit(run_main(main))
