"""Record one rollout of a method on a preset to a self-contained .npz (see README, Recordings)."""

from __future__ import annotations

import sys
from dataclasses import dataclass
from typing import ClassVar

from amot_mj.cli import arg, check_out, check_range, config_overrides, parse, run_main, set_arg
from amot_mj.policies.registry import METHODS
from amot_mj.text import plural


@dataclass
class Args:
    """Record a rollout: qpos, mocap, ctrl, actions, assignment, coverage and metrics per step."""

    EXAMPLES: ClassVar[tuple[str, ...]] = (
        "amot-mj record --method hrl --preset n4m5 --out recordings/hrl.npz",
        "amot-mj record --method greedy --preset n6m6 --seed 1000001",)

    out: str = arg("recordings/rollout.npz", "output .npz path", path=True)
    method: str = arg("greedy", "the method to run (amot-mj list methods says what each is)",
                      choices=METHODS)
    preset: str = arg("n4m5", "preset name or YAML path")
    seed: int = arg(1_000_000, "episode seed")
    episode_steps: int | None = arg(None, "override the episode length")
    set: list[str] = set_arg()
    path: str | None = arg(None, "run or policy folder for trained methods (default: the shipped "
                           "policy)", path=True)
    progress: bool = arg(True, "show a progress bar over the episode's steps")


def main(argv=None):
    """Run ``amot-mj record`` with ``argv`` (default: the command line)."""
    a = parse(Args, argv)
    check_range("seed", a.seed, 0, 2 ** 32 - 1)
    if a.episode_steps is not None:
        check_range("episode_steps", a.episode_steps, 1, 1_000_000)
    check_out("out", a.out, (".npz",))
    from amot_mj.config import load_config
    from amot_mj.render.recording import record_rollout

    cfg = load_config(a.preset, **config_overrides(a, {"episode_steps": "episode_steps"}))
    rec = record_rollout(cfg, a.method, a.seed, path=a.path, progress=a.progress)
    rec.save(a.out)
    print(f"recorded {plural(rec.steps, 'step')} of {a.method} on {cfg.name} (seed {a.seed}), mean VDM2C "
          f"{100 * rec.vdm2c[1:].mean():.2f} -> {a.out}")


if __name__ == "__main__":
    sys.exit(run_main(main))
