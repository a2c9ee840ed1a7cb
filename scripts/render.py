#!/usr/bin/env python
"""Render a recording (or a fresh rollout) to MP4, headless: overview + every camera, labelled."""

from __future__ import annotations

import sys
from dataclasses import dataclass
from pathlib import Path

from amot_mj.cli import arg, check_out, check_range, parse, run_main
from amot_mj.errors import UsageError


@dataclass
class Args:
    """Render RECORDING.npz to videos/<name>.mp4, or run --method/--preset/--seed and render it."""

    recording: str | None = arg(None, "a .npz recording (omit to run --method on --preset)",
                                positional=True)
    out: str | None = arg(None, "output MP4 (default videos/<name>.mp4)")
    method: str = arg("greedy", "method to run when no recording is given")
    preset: str = arg("n4m5", "preset to run when no recording is given")
    seed: int = arg(1_000_000, "episode seed when no recording is given")
    episode_steps: int | None = arg(None, "episode length when no recording is given")
    path: str | None = arg(None, "run or policy folder for trained methods")
    fps: int = arg(10, "frames per second (one frame per control step)")
    still: int | None = arg(None, "also write the tiled frame of this step as a PNG")
    still_out: str | None = arg(None, "PNG path for --still (default: beside the MP4)")
    progress: bool = arg(True, "show a progress bar")


def main(argv=None) -> int:
    a = parse(Args, argv)
    check_range("seed", a.seed, 0, 2 ** 32 - 1)
    check_range("fps", a.fps, 1, 240)
    if a.episode_steps is not None:
        check_range("episode_steps", a.episode_steps, 1, 1_000_000)
    if a.still_out is not None and a.still is None:
        raise UsageError("--still-out names the PNG of --still STEP; give --still too")
    if a.still is not None:
        check_range("still", a.still, 0, 1_000_000)
    check_out("out", a.out, (".mp4",))
    check_out("still_out", a.still_out, (".png",))
    from amot_mj.render.recording import load_recording, record_rollout
    from amot_mj.render.video import render_recording

    if a.recording:
        rec = load_recording(a.recording)
        name = Path(a.recording).stem
    else:
        from amot_mj.config import load_config

        cfg = load_config(a.preset, **({} if a.episode_steps is None else
                                       {"episode_steps": a.episode_steps}))
        rec = record_rollout(cfg, a.method, a.seed, path=a.path)
        name = f"{a.method}_{cfg.name}_seed{a.seed}"
    out = a.out or f"videos/{name}.mp4"
    if a.still is not None and a.still > rec.steps:
        raise UsageError(f"--still {a.still} is beyond the recording's {rec.steps} steps")
    stats = render_recording(rec, out, fps=a.fps, progress=a.progress)
    if a.still is not None:
        from amot_mj.render.video import render_still

        png = a.still_out or str(Path(out).with_suffix(f".step{a.still}.png"))
        render_still(rec, a.still, png)
        print(f"wrote {png}")
    w, h = stats["size"]
    print(f"wrote {stats['path']}: {stats['frames']} frames {w}x{h} in {stats['seconds']:.1f} s "
          f"({stats['ms_per_camera_view']:.1f} ms per camera view)")
    return 0


if __name__ == "__main__":
    sys.exit(run_main(main))
