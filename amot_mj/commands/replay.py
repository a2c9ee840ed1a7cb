"""Inspect a recording in dm_control with no viewer: summary table, --check, one rendered view;
--rerun converts it to a Rerun .rrd for the interactive viewer (--serve: in the browser)."""

from __future__ import annotations

import sys
from dataclasses import dataclass
from typing import ClassVar

from amot_mj.cli import arg, check_out, check_range, parse, run_main
from amot_mj.errors import UsageError
from amot_mj.text import plural


@dataclass
class Args:
    """Replay a recording: per-step summary; --check recomputes metrics; --step/--camera/--out
    renders one view."""

    EXAMPLES: ClassVar[tuple[str, ...]] = (
        "amot-mj replay recordings/hrl.npz",
        "amot-mj replay recordings/hrl.npz --check",
        "amot-mj replay recordings/hrl.npz --step 120 --camera 2 --out view.png")

    recording: str = arg(help="the .npz recording", path=True)
    check: bool = arg(False, "recompute coverage and metrics at every step and compare")
    step: int | None = arg(None, "step to show or render (0 = after reset)")
    camera: str | None = arg(None, "camera to render (e.g. rig0/cam0, or overview)")
    out: str | None = arg(None, "PNG path for the rendered view (needs --step and --camera)",
                          path=True)
    every: int = arg(1, "print every N-th step in the summary table")
    rerun: str | None = arg(None, "write the recording as a Rerun .rrd here (needs the viz extra)",
                            path=True)
    images: bool = arg(False, "with --rerun: also log every camera's view (JPEG) at every step")
    serve: bool = arg(False, "with --rerun: serve the .rrd in Rerun's web viewer on localhost")
    web_port: int = arg(9090, "with --serve: the web viewer's port")
    grpc_port: int = arg(9876, "with --serve: the port the viewer streams the recording from")


def main(argv=None) -> int:
    """Entry point of the replay command: check a recording against a replay, render one camera view
    at a step, print recorded steps, or convert the recording to a Rerun file. Returns the exit
    status (1 when ``--check`` finds mismatches, else 0); bad arguments raise UsageError."""
    a = parse(Args, argv)
    from amot_mj.render.replay import Replay

    check_range("every", a.every, 1, 10 ** 9)
    check_out("out", a.out, (".png", ".jpg", ".jpeg"))
    if a.rerun is not None:
        if a.check or a.step is not None or a.camera or a.out:
            raise UsageError("--rerun converts the whole recording; run --check, --step, "
                             "--camera and --out without it")
        return to_rerun(a)
    if a.images or a.serve:
        raise UsageError("--images and --serve go with --rerun OUT.rrd")
    rp = Replay.from_file(a.recording)
    if a.out or a.camera:
        if a.step is None or a.camera is None or a.out is None:
            raise UsageError("rendering a view needs all of --step, --camera and --out")
        return render_view(rp, a.step, a.camera, a.out)
    if a.check:
        bad = rp.check()
        for mm in bad[:50]:
            print(f"step {mm.step:4d} {mm.what}: recorded {mm.recorded} replayed {mm.replayed}")
        print(f"check: {plural(rp.steps + 1, 'step')}, {plural(len(bad), 'mismatch')}"
              + (" - recording reproduces exactly" if not bad else ""))
        return 1 if bad else 0
    steps = [rp.check_step(a.step)] if a.step is not None else range(0, rp.steps + 1, a.every)
    rows = list(rp.summary_rows())
    print(f"{rp.rec.method} on {rp.rec.preset}, seed {rp.rec.seed}, {plural(rp.steps, 'step')}; "
          f"cameras {rp.camera_names}")
    print(f"{'step':>5} {'VDM2C':>6}  coverage (target: cameras)")
    for t in steps:
        _, v, cov = rows[t]
        cells = "  ".join(f"{tn}:{'+'.join(c.split('/')[1] for c in cams) or '-'}"
                          for tn, cams in cov.items())
        print(f"{t:5d} {100 * v:6.1f}  {cells}")
    return 0


def to_rerun(a) -> int:
    """Convert ``a.recording`` to the Rerun file ``a.rerun`` (optionally with camera images and
    serving it in the web viewer); returns 0."""
    from amot_mj.render.recording import load_recording
    from amot_mj.render.rerun_cli import check_cli, export

    check_cli(a.web_port, a.grpc_port, a.rerun)  # a missing extra fails before any work
    export([(load_recording(a.recording), a.rerun)], images=a.images, serve_after=a.serve,
           web_port=a.web_port, grpc_port=a.grpc_port, progress=True)
    return 0


def render_view(rp, step: int, camera: str, out: str) -> int:
    """Render camera ``camera`` of the replayed recording ``rp`` at control step ``step`` and write
    the image to ``out`` (.png / .jpg); returns 0."""
    import imageio.v2 as imageio

    from amot_mj.drawing.offscreen import make_renderer, scene_option

    rp.check_camera(camera)
    physics = rp.seek(step)
    cfg = rp.cfg
    r = make_renderer(physics.model.ptr, cfg.render_height, cfg.render_width)
    r.update_scene(physics.data.ptr, camera=camera, scene_option=scene_option())
    imageio.imwrite(out, r.render())
    r.close()
    print(f"wrote {out} ({camera} at step {step})")
    return 0


if __name__ == "__main__":
    sys.exit(run_main(main))
