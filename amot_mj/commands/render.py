"""Render a recording (or a fresh rollout) to MP4, headless: overview + every camera, labelled;
--rerun also writes it as a Rerun .rrd for the interactive viewer."""

from __future__ import annotations

import sys
from dataclasses import dataclass
from pathlib import Path
from typing import ClassVar

from amot_mj.cli import arg, check_out, check_range, config_overrides, parse, run_main, set_arg
from amot_mj.errors import UsageError
from amot_mj.policies.registry import METHODS
from amot_mj.text import plural


@dataclass
class Args:
    """Render RECORDING.npz to videos/<name>.mp4, or run --method/--preset/--seed and render it."""

    EXAMPLES: ClassVar[tuple[str, ...]] = (
        "amot-mj render recordings/hrl.npz",
        "amot-mj render --method hrl --preset n4m5 --episode-steps 200",)

    recording: str | None = arg(None, "a .npz recording (omit to run --method on --preset)",
                                positional=True, path=True)
    out: str | None = arg(None, "output MP4 (default: videos/<name>.mp4)", path=True)
    method: str = arg("greedy", "method to run when no recording is given",
                      choices=METHODS)
    preset: str = arg("n4m5", "preset to run when no recording is given")
    seed: int = arg(1_000_000, "episode seed when no recording is given")
    episode_steps: int | None = arg(None, "episode length when no recording is given")
    set: list[str] = set_arg()
    path: str | None = arg(None, "run or policy folder for trained methods", path=True)
    fps: int = arg(10, "frames per second (one frame per control step)")
    still: int | None = arg(None, "also write the tiled frame of this step as a PNG")
    still_out: str | None = arg(None, "PNG path for --still (default: beside the MP4)", path=True)
    progress: bool = arg(True, "show a progress bar")
    rerun: str | None = arg(None, "also write a Rerun .rrd here (needs the viz extra)", path=True)
    images: bool = arg(False, "with --rerun: also log every camera's view (JPEG) at every step")
    video: bool = arg(True, "write the MP4 (--no-video with --rerun writes only the .rrd)")
    serve: bool = arg(False, "with --rerun: serve the .rrd in Rerun's web viewer on localhost")
    web_port: int = arg(9090, "with --serve: the web viewer's port")
    grpc_port: int = arg(9876, "with --serve: the port the viewer streams the recording from")


def main(argv=None) -> int:
    """Run ``amot-mj render`` with ``argv`` (default: the command line)."""
    a = parse(Args, argv)
    from amot_mj.errors import UsageError

    check_range("seed", a.seed, 0, 2 ** 32 - 1)
    check_range("fps", a.fps, 1, 240)
    if a.episode_steps is not None:
        check_range("episode_steps", a.episode_steps, 1, 1_000_000)
    if a.still_out is not None and a.still is None:
        raise UsageError("--still-out names the PNG of --still STEP; give --still too")
    if a.recording and (a.set or a.episode_steps is not None):
        raise UsageError("--set and --episode-steps build the config of a new rollout; a "
                         "recording keeps its own (leave them out, or leave out the recording)")
    if a.still is not None:
        check_range("still", a.still, 0, 1_000_000)
    check_out("out", a.out, (".mp4",))
    check_out("still_out", a.still_out, (".png",))
    from amot_mj.render.recording import load_recording, record_rollout

    if a.rerun is None and (a.images or a.serve or not a.video):
        raise UsageError("--images, --serve and --no-video go with --rerun OUT.rrd")
    if a.rerun is not None:
        from amot_mj.render.rerun_cli import check_cli

        check_cli(a.web_port, a.grpc_port, a.rerun)  # a missing extra fails before any work
    if a.recording:
        rec = load_recording(a.recording)
        name = Path(a.recording).stem
    else:
        from amot_mj.config import load_config

        cfg = load_config(a.preset, **config_overrides(a, {"episode_steps": "episode_steps"}))
        rec = record_rollout(cfg, a.method, a.seed, path=a.path)
        name = f"{a.method}_{cfg.name}_seed{a.seed}"
    if a.video:
        write_video(a, rec, name)
    if a.rerun is not None:
        from amot_mj.render.rerun_cli import export

        export([(rec, a.rerun)], images=a.images, serve_after=a.serve, web_port=a.web_port,
               grpc_port=a.grpc_port, progress=a.progress)
    return 0


def write_video(a, rec, name: str) -> None:
    """Render ``rec`` to ``a.out`` (default ``videos/<name>.mp4``) and its still, if asked."""
    from amot_mj.render.video import render_recording

    out = a.out or f"videos/{name}.mp4"
    if a.still is not None and a.still > rec.steps:
        raise UsageError(f"--still {a.still} is beyond the recording's {plural(rec.steps, 'step')}")
    stats = render_recording(rec, out, fps=a.fps, progress=a.progress)
    if a.still is not None:
        from amot_mj.render.video import render_still

        png = a.still_out or str(Path(out).with_suffix(f".step{a.still}.png"))
        render_still(rec, a.still, png)
        print(f"wrote {png}")
    w, h = stats["size"]
    print(f"wrote {stats['path']}: {plural(stats['frames'], 'frame')} {w}x{h} in {stats['seconds']:.1f} s "
          f"({stats['ms_per_camera_view']:.1f} ms per camera view)")


if __name__ == "__main__":
    sys.exit(run_main(main))
