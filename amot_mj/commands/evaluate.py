"""Evaluate methods on a preset: VDM2C / M2C / coverage mean +- std (x100), printed and as JSON;
--rerun DIR also writes every episode as a Rerun .rrd for the interactive viewer."""

from __future__ import annotations

import sys
from dataclasses import dataclass
from typing import ClassVar

from amot_mj.cli import arg, config_overrides, parse, run_main, set_arg
from amot_mj.policies.registry import METHODS


@dataclass
class Args:
    """Evaluate one or more methods on one preset."""

    EXAMPLES: ClassVar[tuple[str, ...]] = (
        "amot-mj evaluate --preset n4m5 --methods greedy hrl oracle --episodes 20",
        "amot-mj evaluate --preset n6m6-occ --methods mappo --path runs/mappo_n6m6-occ",
        "amot-mj evaluate --layout n8m10 --methods greedy scripted --episodes 10",)

    preset: str = arg("n4m5", "preset name (n4m5 n4m6 n4m7 n6m5 n6m6, with occluders n4m5-occ "
                      "n6m6-occ), layout name (amot-mj list layouts) or a YAML config path")
    layout: str | None = arg(None, "a layout instead of --preset: n<N>m<M> (N cameras on the "
                             "perimeter, M targets, every other field as the config's) or a "
                             "held-out "
                             "layout's n<N>m<M>-random (n5m6-random n8m10-random n3m4-random)")
    methods: list[str] = arg(default_factory=lambda: ["greedy", "oracle"],
                             help="the methods to evaluate (amot-mj list methods says what each "
                                  "is)", choices=METHODS)
    episodes: int = arg(20, "evaluation episodes per method")
    split: str = arg("evaluation", "seed range: evaluation (development evaluation, from "
                     "1,000,000), validation (development choices, from 900,000), selection "
                     "(protocol 2's choices of trials and seeds, from 3,000,000) or test (the "
                     "first protocol's one final read, from 2,000,000); see amot_mj/seeds.py "
                     "(test2 is read by a frozen sweep's report only)",
                     choices=("evaluation", "validation", "selection", "test"))
    seed: int | None = arg(None, "first seed (default: the start of the split's range)")
    episode_steps: int | None = arg(None, "override the episode length (control steps)")
    set: list[str] = set_arg()
    path: str | None = arg(None, "run or policy folder for a trained method (default: the shipped "
                           "policy)", path=True)
    out: str | None = arg(None, "write the results as JSON here", path=True)
    progress: bool = arg(True, "show progress bars")
    rerun: str | None = arg(None, "also write every episode as a Rerun .rrd into this folder, "
                            "<method>_<preset>_seed<seed>.rrd (the episodes are run once more "
                            "with their seeds and recorded; needs the viz extra)", path=True)
    images: bool = arg(False, "with --rerun: also log every camera's view (JPEG) at every step")
    serve: bool = arg(False, "with --rerun: serve the .rrd files in Rerun's web viewer on "
                      "localhost")
    web_port: int = arg(9090, "with --serve: the web viewer's port")
    grpc_port: int = arg(9876, "with --serve: the port the viewer streams the recordings from")


def main(argv=None) -> list[dict]:
    """Run ``amot-mj evaluate`` with ``argv`` (default: the command line)."""
    a = parse(Args, argv)
    from amot_mj import seeds
    from amot_mj.config import load_config
    from amot_mj.errors import UsageError
    from amot_mj.policies import METHODS

    if a.layout is not None:
        from amot_mj.layouts import LAYOUT_NAME

        if a.preset != Args.preset:
            raise UsageError(f"give --preset or --layout, not both (got --preset {a.preset} and "
                             f"--layout {a.layout})")
        if LAYOUT_NAME.fullmatch(a.layout) is None:
            raise UsageError(f"--layout {a.layout!r} is not a layout name: give n<N>m<M> "
                             "(n8m10) or a held-out layout's n<N>m<M>-random; a preset or a "
                             "YAML file goes to --preset")
    cfg = load_config(a.layout or a.preset,
                      **config_overrides(a, {"episode_steps": "episode_steps"}))
    seed = seeds.split_seeds(a.split, a.seed, a.episodes).start  # fails before any work
    unknown = sorted(set(a.methods) - set(METHODS))
    if unknown:
        from amot_mj.text import noun_for

        raise UsageError(f"unknown {noun_for(len(unknown), 'method')} {unknown}; available: "
                         f"{list(METHODS)}")
    if a.path is not None:  # a MARL policy folder's description, before any env is built
        from amot_mj.policies.marl import check_policy_folder
        from amot_mj.policies.registry import MARL_GENERALISTS

        for m in a.methods:
            if m in ("mappo", "mappo_bc", "maddpg", *MARL_GENERALISTS):
                check_policy_folder(MARL_GENERALISTS.get(m, m), a.path, cfg.name)
    if a.rerun is None and (a.images or a.serve):
        raise UsageError("--images and --serve go with --rerun DIR")
    if a.out is not None:
        from amot_mj.cli import check_out

        check_out("out", a.out)  # a folder, or a place that cannot be written: before the work
    if a.rerun is not None:
        from pathlib import Path

        from amot_mj.cli import check_writable

        if Path(a.rerun).exists() and not Path(a.rerun).is_dir():
            raise UsageError(f"--rerun {a.rerun} is a file; give a folder for the .rrd files")
        check_writable("--rerun", a.rerun)
        from amot_mj.render.rerun_cli import check_cli

        check_cli(a.web_port, a.grpc_port)  # a missing extra fails before any work
    from amot_mj.evaluate import evaluate, format_policy, format_result

    results = []
    for m in a.methods:
        r = evaluate(cfg, m, a.episodes, seed, path=a.path, progress=a.progress, split=a.split)
        print(format_result(r), flush=True)
        print(format_policy(r), flush=True)
        results.append(r)
    if a.out:
        from amot_mj.evaluate import write_json

        write_json({"preset": cfg.name, "config": cfg.to_dict(), "results": results}, a.out)
        print(f"wrote {a.out}")
    if a.rerun is not None:
        write_rerun(a, cfg, seed)
    return results


def write_rerun(a, cfg, seed: int) -> None:
    """Every episode of every method, recorded again from its seed, as one .rrd each."""
    from pathlib import Path

    from amot_mj.render.recording import record_rollout
    from amot_mj.render.rerun_cli import export, serve

    paths = []
    for m in a.methods:
        for s in range(seed, seed + a.episodes):
            rec = record_rollout(cfg, m, s, path=a.path)
            st = export([(rec, Path(a.rerun) / f"{m}_{cfg.name}_seed{s}.rrd")], images=a.images,
                        progress=a.progress)
            paths.append(st[0]["path"])
    if a.serve:
        serve(paths, web_port=a.web_port, grpc_port=a.grpc_port)

if __name__ == "__main__":
    sys.exit(run_main(main))
