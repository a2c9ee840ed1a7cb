"""MP4 from a recording, headless (imageio-ffmpeg)."""

from __future__ import annotations

import time
from pathlib import Path

import imageio.v2 as imageio
from tqdm.auto import tqdm

from amot_mj.config import from_json
from amot_mj.drawing.frames import FrameRenderer
from amot_mj.io import atomic_write
from amot_mj.render.recording import Recording


def frame_text(rec: Recording, t: int) -> str:
    """The caption of frame ``t``: preset, method, seed, step, the step's VDM2C and (after step 0)
    its mean over steps 1..t, in percent.

    Args:
        rec: The recording.
        t: The row, 0..T (0: after the reset).

    Returns:
        The one-line caption.
    """
    mean = float(rec.vdm2c[1:t + 1].mean()) if t else float("nan")
    return (f"{rec.preset} {rec.method} seed {rec.seed}  t={t:3d}  VDM2C {100 * rec.vdm2c[t]:5.1f}"
            + (f"  mean {100 * mean:5.1f}" if t else ""))


def _present(rec: Recording, t: int):
    """Row t's cameras present, where the recording has them (None: every camera)."""
    return None if rec.cams_present is None else rec.cams_present[t]


def render_still(rec: Recording, t: int, out: str | Path) -> None:
    """The tiled frame of step t as a PNG.

    Args:
        rec: The recording.
        t: The row, 0..T (0: after the reset).
        out: The PNG's path, written atomically.

    Raises:
        StepOutOfRange: ``t`` is not an int in 0..T.
        GLUnavailableError: No GL context could be made.
    """
    if isinstance(t, bool) or not isinstance(t, int) or not 0 <= t <= rec.steps:
        from amot_mj.render.replay import StepOutOfRange

        raise StepOutOfRange(f"step {t} is out of range: this recording has steps 0..{rec.steps}")
    fr = FrameRenderer(rec.xml, from_json(rec.config_json), rec.camera_names, rec.target_names)
    assignment = rec.assignment[t] if rec.has_assignment else None
    img = fr.frame(rec.qpos[t], rec.mocap_pos[t], rec.coverage_matrix[t], assignment,
                   frame_text(rec, t), _present(rec, t))
    fr.close()
    atomic_write(out, lambda tmp: imageio.imwrite(tmp, img))


def render_recording(rec: Recording, out: str | Path, fps: int = 10, progress: bool = True,
                     max_steps: int | None = None) -> dict:
    """Render every step of ``rec`` to ``out`` (MP4, H.264).

    Args:
        rec: The recording.
        out: The MP4's path, written atomically.
        fps: Frames per second of the video (one frame per control step).
        progress: Show a progress bar over the frames.
        max_steps: Render rows 0..max_steps only; None: every row.

    Returns:
        Timing figures: ``frames`` (rows rendered), ``size`` ((width, height) pixels),
        ``seconds`` (wall time), ``ms_per_camera_view`` and ``path`` (``out`` as a str).

    Raises:
        GLUnavailableError: No GL context could be made.
    """
    out = Path(out)
    cfg = from_json(rec.config_json)
    t0 = time.perf_counter()
    fr = FrameRenderer(rec.xml, cfg, rec.camera_names, rec.target_names)
    rows = rec.steps + 1 if max_steps is None else min(rec.steps, max_steps) + 1

    def write(tmp):
        writer = imageio.get_writer(tmp, fps=fps, codec="libx264", quality=7,
                                    macro_block_size=16, ffmpeg_log_level="error")
        try:
            for t in tqdm(range(rows), desc=f"render {out.name}", disable=not progress,
                          leave=False):
                assignment = rec.assignment[t] if rec.has_assignment else None
                writer.append_data(fr.frame(rec.qpos[t], rec.mocap_pos[t],
                                            rec.coverage_matrix[t], assignment,
                                            frame_text(rec, t), _present(rec, t)))
        finally:
            writer.close()

    atomic_write(out, write)
    stats = {"frames": rows, "size": fr.size, "seconds": time.perf_counter() - t0,
             "ms_per_camera_view": 1000 * fr.view_seconds / max(fr.views, 1), "path": str(out)}
    fr.close()
    return stats
