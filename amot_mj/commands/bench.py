"""`amot-mj bench`: environment steps per second against a floor measured in the same run,
and the trainers' throughput; the measurements live in `amot_mj.bench` (its docstring says what
each mode times)."""

from __future__ import annotations

import sys
from dataclasses import dataclass
from typing import ClassVar

from amot_mj.cli import arg, parse, run_main
from amot_mj.config import ALL_PRESETS, TABLE1_PRESETS, load_config
from amot_mj.policies.registry import METHODS


@dataclass
class Args:
    """Benchmark env steps/s against the bare mj_step + geometry floor."""

    EXAMPLES: ClassVar[tuple[str, ...]] = (
        "amot-mj bench --presets n6m6 --json > results/bench.json",
        "amot-mj bench --train --train-scale 4",
        "amot-mj bench --eval --eval-methods greedy hrl mappo",)

    presets: list[str] = arg(default_factory=lambda: list(TABLE1_PRESETS), help="presets to measure")
    steps: int = arg(300, "steps per timing (coordinator: steps // period)")
    repeats: int = arg(31, "timings per measurement, env and floor alternating: the median of "
                       "the pairs' ratios is reported, with its interquartile range")
    json: bool = arg(False, "print one JSON object instead of a table")
    detector: str | None = arg(None, "MultiCameraEnv's detector (default: the preset's)",
                               choices=("projection", "render", "none"))
    batched: bool = arg(False, "measure BatchedMultiCameraEnv (MuJoCo Warp) env steps/s against "
                        "--num-worlds, beside the native MultiCameraEnv (needs the [gpu] extra)")
    num_worlds: list[int] = arg(default_factory=lambda: [1, 64, 1024],
                                help="world counts for --batched")
    device: str = arg("cpu", "device for --batched", choices=("cpu", "cuda"))
    sensing: str | None = arg(None, "measure the sensing variants of this preset in one run: "
                              "MultiCameraEnv as it is, with its -occ occluders, and with "
                              "detector: render, each against the preset's own floor")
    threads: bool = arg(False, "time the physics of COPIES copies (mj_step with the substeps, "
                        "kinematics) per vectorised step, serially and split over two threads "
                        "(MuJoCo releases the GIL), on --presets")
    train: bool = arg(False, "time every trainer (executor and coordinator PPO, MAPPO, MADDPG) "
                      "with its copies stepped one by one, as one batch (where it has one) and "
                      "in --train-workers processes: steps/s, the shares of env stepping, "
                      "inference and updates, and whether the learning curves agree")
    train_workers: int = arg(2, "worker processes for --train's workers configuration")
    train_preset: str = arg("n4m5", "--train's preset (the coordinator runs over the shipped "
                            "K = 3 executors)")
    train_episode_steps: int | None = arg(None, "--train's episode length (default: the "
                                          "preset's)")
    curves: str | None = arg(None, "with --train: keep the runs under this folder and draw "
                             "their learning curves over each other in <folder>/curves.png",
                             path=True)
    train_scale: float = arg(1.0, "--train's run lengths x this (1: about 10-30 s per run)")
    world: bool = arg(False, "time one World of --world-sizes worlds against as many single "
                      "worlds and single envs, each stepping, sensing and encoding")
    world_sizes: list[int] = arg(default_factory=lambda: [256], help="world counts for --world")
    eval: bool = arg(False, "time the evaluation of --eval-methods under torch's own thread "
                     "count (one per core), the package's (amot_mj.threads) and one thread, "
                     "alternating fresh processes")
    eval_methods: list[str] = arg(default_factory=lambda: list(METHODS),
                                  help="methods for --eval", choices=METHODS)
    eval_preset: str = arg("n4m5", "--eval's preset")
    eval_episodes: int = arg(3, "--eval's episodes per method")
    eval_rounds: int = arg(3, "--eval's rounds (each setting once per round)")
    mappo_steps: int = arg(0, "with --batched: also time this many MAPPO training steps on the "
                           "warp backend at each --num-worlds, beside native MAPPO (8 copies)")
    progress: bool = arg(True, "show a progress bar over the cases measured (presets, variants, "
                         "trainers, --eval's rounds) on stderr, where it is a terminal")


def check_args(a) -> None:
    """Every argument in range before anything is timed (one line, exit 2 otherwise)."""
    from amot_mj.cli import check_range
    from amot_mj.devices import MAX_WORLDS, check_device
    from amot_mj.errors import UsageError

    check_range("steps", a.steps, 1, 10 ** 8)
    check_range("repeats", a.repeats, 1, 1000)
    for nw in a.num_worlds:
        check_range("num_worlds", nw, 1, MAX_WORLDS)
    for nw in a.world_sizes:
        check_range("world_sizes", nw, 1, 4096)
    check_device("device", a.device)
    check_range("train_workers", a.train_workers, 1, 64)
    check_range("mappo_steps", a.mappo_steps, 0, 10 ** 8)
    check_range("eval_episodes", a.eval_episodes, 1, 10_000)
    check_range("eval_rounds", a.eval_rounds, 1, 100)
    bad = [m for m in a.eval_methods if m not in METHODS]
    if bad:
        raise UsageError(f"--eval-methods {bad} are not methods; choose from {', '.join(METHODS)}")
    if a.eval_preset not in ALL_PRESETS:
        load_config(a.eval_preset)
    if a.train_episode_steps is not None:
        check_range("train_episode_steps", a.train_episode_steps, 1, 1_000_000)
    if not 0.0 < a.train_scale <= 1000.0:
        raise UsageError(f"--train-scale {a.train_scale} must be in (0, 1000]")
    for p in a.presets + ([a.sensing] if a.sensing else []):
        if p not in ALL_PRESETS:
            load_config(p)  # a YAML path, or the error naming the presets
    if a.detector not in (None, "projection", "render", "none"):
        raise UsageError(f"--detector {a.detector!r} is not projection, render or none")


def main(argv=None):
    """Run ``amot-mj bench`` with ``argv`` (default: the command line)."""
    a = parse(Args, argv)
    check_args(a)
    from amot_mj import bench  # the envs and trainers load after the arguments are checked

    return bench.run(a)


if __name__ == "__main__":
    sys.exit(run_main(main))
