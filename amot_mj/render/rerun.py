"""Interactive replay with Rerun: an episode as an ``.rrd`` file to scrub, orbit and inspect.

    from amot_mj.render.recording import load_recording
    from amot_mj.render.rerun import write_rrd
    write_rrd(load_recording("rollout.npz"), "rollout.rrd", images=True)
    # then: rerun rollout.rrd   (or scripts/replay.py rollout.npz --rerun rollout.rrd --serve)

What the file holds (entity paths; timelines ``step``, the recording's row, 0 = after reset, and
``sim_time``, seconds of simulated time):

==========================================  =================================================
``/world/arena/<geom>``                     static: the floor and curbs (boxes), logged once
``/world/arena/occluders/<geom>``           static: the occluders (boxes, cylinders)
``/world/cameras/rig{i}/cam{i}``            every step: `Transform3D` (cam_xpos, cam_xmat)
``/world/cameras/rig{i}/cam{i}/image``      static `Pinhole` (the camera's fovy at the render
                                            resolution and aspect, MuJoCo's axes RUB);
                                            with ``images``: a JPEG of the camera's view
``/world/targets/target{j}``                every step: the true position, coloured by how many
                                            cameras cover it (red 0, amber 1, green 2+)
``/world/triangulated/target{j}``           the triangulated position (empty where fewer than
                                            two cameras cover it) and ``.../error_line``, a
                                            line from the truth to it
``/world/assignment/rig{i}/cam{i}``         lines camera -> each target it was assigned
``/metrics/{vdm2c,m2c,coverage,rmse}``      scalars; rmse over the step's triangulated targets
``/error/target{j}``                        the target's reconstruction error (m)
``/pan_tilt/rig{i}/cam{i}/{pan,tilt}``      joint angles in degrees
==========================================  =================================================

The triangulation is the environment's: the detector and DLT of `amot_mj.reconstruction`, with
the detector's generator seeded from the recording's seed (`reconstruction.detector_rng`) and
one draw per row, as the environment draws it, so the errors equal the environment's
``info["reconstruction_error"]`` (where ``info["reconstructed"]``) for every method that senses from its own cameras (all but the
Oracle, which draws once more per step for its own best poses).

``rerun`` is imported lazily: amot_mj imports without it, and a missing (or other) version
gives `RerunUnavailableError`, one line naming the extra to install. ``.rrd`` files are tied to
the Rerun version that wrote them; amot_mj pins ``rerun-sdk`` (`RERUN_VERSION`) in its ``viz``
extra.
"""

from __future__ import annotations

import time
from pathlib import Path

import numpy as np

from amot_mj.errors import AmotError, UsageError
from amot_mj.extras import install_hint
from amot_mj.render.episode_arrays import EpisodeArrays, episode_arrays
from amot_mj.render.rerun_arena import log_static_arena
from amot_mj.text import plural

RERUN_VERSION = "0.41.0"
APPLICATION_ID = "amot_mj"
JPEG_QUALITY = 80
ESTIMATE_RGB = (255, 255, 255)


def count_colors() -> np.ndarray:
    """(3, 3) uint8 RGB of a target covered by 0, 1, 2+ cameras: the video's colours."""
    from amot_mj.drawing.frames import COUNT_RGBA

    return np.round(COUNT_RGBA[:, :3] * 255).astype(np.uint8)


def camera_color(i: int) -> list[int]:
    """RGB of camera i: the colour of its frustum in the video."""
    from amot_mj.drawing.frames import CAM_RGB

    return [round(255 * c) for c in CAM_RGB[i % len(CAM_RGB)]]


class RerunUnavailableError(AmotError, ImportError):
    """rerun-sdk is missing, or not the version amot_mj writes .rrd files with."""


def import_rerun():
    """The ``rerun`` module at `RERUN_VERSION`, or `RerunUnavailableError` naming the fix."""
    try:
        import rerun as rr
    except ImportError as err:
        raise RerunUnavailableError(
            f"writing a Rerun recording (.rrd) needs rerun-sdk=={RERUN_VERSION}, which is not "
            f"installed ({err}); install amot_mj's viz extra: {install_hint('viz')}") from None
    version = getattr(rr, "__version__", "unknown")
    if version != RERUN_VERSION:
        raise RerunUnavailableError(
            f"rerun-sdk {version} is installed, but amot_mj writes .rrd files with rerun-sdk=="
            f"{RERUN_VERSION} (a file opens only in the viewer of its version); install amot_mj's "
            f"viz extra: {install_hint('viz')}")
    return rr


def camera_entity(name: str) -> str:
    """The entity path of camera ``name`` (``rig{i}/cam{i}``)."""
    return f"/world/cameras/{name}"


def target_entity(name: str) -> str:
    """The entity path of target ``name``."""
    return f"/world/targets/{name}"


def _strips(rr, entity, times, starts, ends, rows, color, radius, stream) -> None:
    """Per row, line strips start -> end (``rows``: the row of each strip, sorted); a row without
    strips gets an empty batch, which clears the previous row's lines."""
    counts = np.bincount(np.asarray(rows, dtype=np.int64), minlength=len(times[0].times))
    strips = np.stack([starts, ends], axis=1).reshape(-1, 2, 3)
    cols = rr.LineStrips3D.columns(strips=list(strips)).partition(counts)
    stream.send_columns(entity, indexes=times, columns=cols)
    stream.log(entity, rr.LineStrips3D.from_fields(colors=[color], radii=[radius]), static=True)


def log_recording(rec, stream, images: bool = False, arrays: EpisodeArrays | None = None,
                  progress: bool = False) -> EpisodeArrays:
    """Log the recording ``rec`` to the Rerun ``stream`` (a ``rerun.RecordingStream``)."""
    rr = import_rerun()
    from amot_mj.config import from_json

    cfg = from_json(rec.config_json)
    ep = episode_arrays(rec, cfg) if arrays is None else arrays
    rows = rec.steps + 1
    steps = np.arange(rows)
    times = [rr.TimeColumn("step", sequence=steps), rr.TimeColumn("sim_time", duration=ep.sim_time)]
    W, H = cfg.render_width, cfg.render_height
    stream.log("/world", rr.ViewCoordinates.RIGHT_HAND_Z_UP, static=True)
    stream.log("/", rr.TextDocument(
        f"{rec.method} on {rec.preset}, seed {rec.seed}: {plural(rec.steps, 'control step')} of "
        f"{cfg.timestep * cfg.substeps:g} s, {plural(len(rec.camera_names), 'camera')}, "
        f"{plural(len(rec.target_names), 'target')}.\n\nTargets: red = seen by no camera, amber = one, "
        "green = two or more (triangulated, white point and line to the truth). Lines from a "
        "camera: the coordinator's assignment."), static=True)
    log_static_arena(rr, stream, rec)

    from amot_mj.reconstruction import intrinsics

    K = np.asarray(intrinsics(cfg))
    for i, cam in enumerate(rec.camera_names):
        e = camera_entity(cam)
        stream.send_columns(e, indexes=times, columns=rr.Transform3D.columns(
            translation=ep.cam_xpos[:, i], mat3x3=ep.cam_xmat[:, i]))
        color = camera_color(i)
        stream.log(f"{e}/image", rr.Pinhole(image_from_camera=K, resolution=[W, H],
                                            camera_xyz=rr.ViewCoordinates.RUB,
                                            image_plane_distance=0.15 * cfg.max_range,
                                            color=color), static=True)
        deg = np.degrees(ep.pan_tilt[:, i])
        for k, joint in enumerate(("pan", "tilt")):
            stream.send_columns(f"/pan_tilt/{cam}/{joint}", indexes=times,
                                columns=rr.Scalars.columns(scalars=deg[:, k]))
    counts = np.minimum(rec.coverage_matrix.sum(axis=1), 2)  # (T+1, m)
    palette = count_colors()
    radius = max(float(cfg.target_radius), 0.015 * cfg.arena_size)  # visible from afar
    for j, tn in enumerate(rec.target_names):
        e = target_entity(tn)
        stream.send_columns(e, indexes=times, columns=rr.Points3D.columns(
            positions=ep.target_pos[:, j], colors=palette[counts[:, j]]))
        stream.log(e, rr.Points3D.from_fields(radii=[radius], labels=[tn], show_labels=False),
                   static=True)
    if ep.estimate is not None:
        ok = np.isfinite(ep.error)  # (T+1, m)
        for j, tn in enumerate(rec.target_names):
            e = f"/world/triangulated/{tn}"
            r = np.flatnonzero(ok[:, j])
            stream.send_columns(e, indexes=times, columns=rr.Points3D.columns(
                positions=ep.estimate[r, j]).partition(ok[:, j].astype(np.int64)))
            stream.log(e, rr.Points3D.from_fields(radii=[0.6 * radius], colors=[ESTIMATE_RGB]),
                       static=True)
            _strips(rr, f"{e}/error_line", times, ep.target_pos[r, j], ep.estimate[r, j], r,
                    ESTIMATE_RGB, rr.components.Radius.ui_points(1.5), stream)
            if len(r):
                stream.send_columns(f"/error/{tn}", indexes=[
                    rr.TimeColumn("step", sequence=steps[r]),
                    rr.TimeColumn("sim_time", duration=ep.sim_time[r])],
                    columns=rr.Scalars.columns(scalars=ep.error[r, j]))
        sq = np.where(ok, ep.error, 0.0) ** 2
        have = ok.any(axis=1)
        rmse = np.sqrt(sq.sum(axis=1)[have] / ok.sum(axis=1)[have])
        if have.any():
            stream.send_columns("/metrics/rmse", indexes=[
                rr.TimeColumn("step", sequence=steps[have]),
                rr.TimeColumn("sim_time", duration=ep.sim_time[have])],
                columns=rr.Scalars.columns(scalars=rmse))
    for k in ("vdm2c", "m2c", "coverage"):
        stream.send_columns(f"/metrics/{k}", indexes=times,
                            columns=rr.Scalars.columns(scalars=np.asarray(getattr(rec, k))))
    if rec.has_assignment:
        for i, cam in enumerate(rec.camera_names):
            r, j = np.nonzero(rec.assignment[:, i])  # row-major: rows sorted
            _strips(rr, f"/world/assignment/{cam}", times, ep.cam_xpos[r, i],
                    ep.target_pos[r, j], r, camera_color(i),
                    rr.components.Radius.ui_points(1.5), stream)
    if images:
        _log_images(rr, stream, rec, cfg, ep, times, counts, progress)
    return ep


def _log_images(rr, stream, rec, cfg, ep, times, counts, progress) -> None:
    """Every camera's render of every row, JPEG-encoded, targets coloured by coverage count."""
    import cv2
    import mujoco
    from tqdm.auto import tqdm

    from amot_mj.drawing.frames import COUNT_RGBA
    from amot_mj.drawing.offscreen import coarse_planes, make_renderer, scene_option

    model = mujoco.MjModel.from_xml_string(rec.xml)
    coarse_planes(model)
    data = mujoco.MjData(model)
    renderer = make_renderer(model, cfg.render_height, cfg.render_width)
    opt = scene_option()
    cams = [model.camera(c).id for c in rec.camera_names]
    geoms = [model.geom(t).id for t in rec.target_names]
    blobs: list[list[bytes]] = [[] for _ in cams]
    try:
        for t in tqdm(range(rec.steps + 1), desc="rerun images", disable=not progress,
                      leave=False):
            data.qpos[:] = rec.qpos[t]
            data.mocap_pos[:] = rec.mocap_pos[t]
            mujoco.mj_forward(model, data)
            model.geom_rgba[geoms] = COUNT_RGBA[counts[t]]
            for i, cam in enumerate(cams):
                renderer.update_scene(data, camera=cam, scene_option=opt)
                img = renderer.render()
                ok, buf = cv2.imencode(".jpg", img[..., ::-1],
                                       [cv2.IMWRITE_JPEG_QUALITY, JPEG_QUALITY])
                if not ok:
                    raise RuntimeError("JPEG encoding failed")
                blobs[i].append(buf.tobytes())
    finally:
        renderer.close()
    for i, cam in enumerate(rec.camera_names):
        stream.send_columns(f"{camera_entity(cam)}/image", indexes=times,
                            columns=rr.EncodedImage.columns(blob=blobs[i],
                                                            media_type=["image/jpeg"] * len(blobs[i])))


def blueprint(rec, images: bool, cfg=None):
    """The viewer's default layout: the arena in 3D beside the scalars (and the camera views)."""
    import rerun.blueprint as rrb

    from amot_mj.config import from_json

    s = (from_json(rec.config_json) if cfg is None else cfg).arena_size

    plots = rrb.Vertical(
        rrb.TimeSeriesView(origin="/metrics", name="VDM2C, M2C, coverage, RMSE (m)"),
        rrb.TimeSeriesView(origin="/error", name="reconstruction error (m)"),
        rrb.TimeSeriesView(origin="/pan_tilt", name="pan / tilt (deg)"))
    eye = rrb.EyeControls3D(position=[0.5 * s, -0.52 * s, 0.88 * s],  # above the mounts
                            look_target=[0.5 * s, 0.48 * s, 0.12 * s], eye_up=[0.0, 0.0, 1.0])
    arena = rrb.Spatial3DView(origin="/world", name="arena", eye_controls=eye)
    if images:
        views = rrb.Grid(*[rrb.Spatial2DView(origin=f"{camera_entity(c)}/image", name=c)
                           for c in rec.camera_names])
        root = rrb.Vertical(rrb.Horizontal(arena, plots, column_shares=[3, 2]), views,
                            row_shares=[3, 1])
    else:
        root = rrb.Horizontal(arena, plots, column_shares=[3, 2])
    return rrb.Blueprint(root, rrb.BlueprintPanel(state="collapsed"),
                         rrb.SelectionPanel(state="collapsed"), rrb.TimePanel(state="collapsed", timeline="step", fps=10))


def write_rrd(rec, out, images: bool = False, progress: bool = False) -> dict:
    """Write ``rec`` to the ``.rrd`` file ``out`` (atomically). Returns figures of the run."""
    rr = import_rerun()
    from amot_mj.io import atomic_write

    out = check_rrd_path(out)
    t0 = time.perf_counter()

    def write(tmp: Path) -> None:
        stream = rr.RecordingStream(APPLICATION_ID, recording_id=_recording_id(rec),
                                    send_properties=False)
        stream.save(tmp, default_blueprint=blueprint(rec, images))
        try:
            stream.send_recording_name(f"{rec.method} {rec.preset} seed {rec.seed}")
            log_recording(rec, stream, images=images, progress=progress)
        finally:
            stream.flush()
            stream.disconnect()

    atomic_write(out, write)
    return {"path": str(out), "rows": rec.steps + 1, "bytes": out.stat().st_size,
            "seconds": time.perf_counter() - t0, "images": images}


def _recording_id(rec) -> str:
    """The same recording gives the same id (Rerun merges files of one id in the viewer)."""
    import hashlib
    import uuid

    h = hashlib.sha256(rec.qpos.tobytes() + rec.mocap_pos.tobytes()
                       + f"{rec.method}|{rec.preset}|{rec.seed}".encode()).digest()
    return str(uuid.UUID(bytes=h[:16], version=4))


def check_rrd_path(path) -> Path:
    """``path`` as a Path, or UsageError unless it names a .rrd file (not a folder)."""
    path = Path(path)
    if path.suffix != ".rrd":
        raise UsageError(f"--rerun {path}: a Rerun recording is a .rrd file; give a name ending "
                         "in .rrd")
    if path.is_dir():
        raise UsageError(f"--rerun {path} is a directory; give a file name ending in .rrd")
    from amot_mj.cli import check_writable

    check_writable("--rerun", path.parent)  # before the work, not after it
    return path
