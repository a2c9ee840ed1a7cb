#!/usr/bin/env python
"""Fig. 5 analogue: training reward and VDM2C vs environment control steps, one line per method.

Reads runs/*/progress.csv (`amot_mj.runtime.curves`; `amot-mj plot RUN` draws one run). The hierarchy's curve is its coordinator phase, shifted right by the
control steps its executors took (they are trained first), so every x is total environment steps.
Greedy and the Oracle are drawn as horizontal lines from the table JSON where it exists.
"""

from __future__ import annotations

import sys
from dataclasses import dataclass
from pathlib import Path

from amot_mj.cli import arg, check_out, check_range, parse, run_main
from amot_mj.errors import UsageError
from amot_mj.io import read_json
from amot_mj.runtime.curves import read_progress, rolling
from amot_mj.text import plural


@dataclass
class Args:
    """Plot learning curves of HRL, MAPPO and MADDPG on one preset."""

    preset: str = arg("n6m5", "preset whose runs to plot")
    runs_dir: str = arg("runs", "where the run folders are")
    table: str = arg("results/table1.json", "table JSON for the Greedy / Oracle reference lines")
    out: str = arg("results/fig5_n6m5.png", "output PNG")
    smooth: int = arg(20, "rolling mean over this many episodes")


def main(argv=None):
    a = parse(Args, argv)
    runs = Path(a.runs_dir)
    if not runs.is_dir():
        raise UsageError(f"--runs-dir {runs} is not a folder; give the folder of the run folders")
    check_out("out", a.out, (".png", ".pdf", ".svg"))
    check_range("smooth", a.smooth, 1, 10 ** 6)
    if Path(a.table).is_file():
        read_json(a.table, "table", ("results",))  # a bad table fails before the drawing
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(1, 2, figsize=(11, 4))
    drawn = 0
    for label, run in [("Ours (HRL)", runs / f"coordinator_{a.preset}"),
                       ("MAPPO", runs / f"mappo_{a.preset}"), ("MADDPG", runs / f"maddpg_{a.preset}")]:
        if not (run / "progress.csv").is_file():
            print(f"no runs for {label} at {run}")
            continue
        data = read_progress(run)
        if data is None:
            continue
        x, rew, vdm = data
        meta = read_json(run / "config.json", "run config", ("config",))
        cfg = meta["config"]
        if meta.get("kind") == "coordinator":
            offset = 0
            ex = Path(meta["executors"])
            for k in range(1, 9):
                f = ex / f"k{k}" / "summary.json"
                if f.is_file():
                    offset += read_json(f, "run summary", ("num_timesteps",))["num_timesteps"]
            x = x + offset
            decisions = -(-cfg["episode_steps"] // cfg["coordinator_period"])
            label += f" (after {plural(offset, 'executor step', fmt=',')})"
        else:
            decisions = cfg["episode_steps"]
        axes[0].plot(x, rolling(rew / decisions, a.smooth), label=label)
        axes[1].plot(x, 100 * rolling(vdm, a.smooth), label=label)
        drawn += 1
    table = Path(a.table)
    if table.is_file():
        res = read_json(table, "table", ("results",))["results"].get(a.preset, {})
        for m, style in (("greedy", ":"), ("oracle", "--")):
            if m in res:
                axes[1].axhline(res[m]["vdm2c"]["mean"], ls=style, c="k", lw=1,
                                label=f"{m.capitalize()} (evaluation)")
    axes[0].set(xlabel="environment control steps", ylabel="training reward per decision",
                title=f"{a.preset}: reward")
    axes[1].set(xlabel="environment control steps", ylabel="training episode VDM2C (%)",
                title=f"{a.preset}: VDM2C")
    for ax in axes:
        ax.grid(alpha=0.3)
        ax.legend(fontsize=8)
    fig.tight_layout()
    Path(a.out).parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(a.out, dpi=120)
    print(f"wrote {a.out} ({plural(drawn, 'method')})")


if __name__ == "__main__":
    sys.exit(run_main(main))
