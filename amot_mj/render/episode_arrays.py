"""A recording replayed in MuJoCo: the camera frames, joint angles and targets of every row, and
the triangulation of every row as the environment computes it (the arrays `amot_mj.render.rerun`
logs)."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

__all__ = ["EpisodeArrays", "episode_arrays"]


@dataclass
class EpisodeArrays:
    """What is logged, per row of a recording (T + 1 rows), from its replayed physics."""

    cam_xpos: np.ndarray  # (T+1, n, 3)
    cam_xmat: np.ndarray  # (T+1, n, 3, 3)
    pan_tilt: np.ndarray  # (T+1, n, 2) radians
    target_pos: np.ndarray  # (T+1, m, 3)
    estimate: np.ndarray | None  # (T+1, m, 3) triangulated, NaN where not; None: no detector
    error: np.ndarray | None  # (T+1, m) metres, NaN where not triangulated
    sim_time: np.ndarray  # (T+1,) seconds


def episode_arrays(rec, cfg=None) -> EpisodeArrays:
    """Replay ``rec`` (a `Recording`) in MuJoCo and triangulate every row as the env does."""
    import mujoco

    from amot_mj import reconstruction
    from amot_mj.config import from_json

    cfg = from_json(rec.config_json) if cfg is None else cfg
    model = mujoco.MjModel.from_xml_string(rec.xml)
    data = mujoco.MjData(model)
    cams = [model.camera(c).id for c in rec.camera_names]
    mocap = [model.body(t).mocapid[0] for t in rec.target_names]
    pan = [model.jnt_qposadr[model.joint(c.split("/")[0] + "/pan").id] for c in rec.camera_names]
    tilt = [model.jnt_qposadr[model.joint(c.split("/")[0] + "/tilt").id] for c in rec.camera_names]
    rows, n, m = rec.steps + 1, len(cams), len(mocap)
    xpos, xmat = np.empty((rows, n, 3)), np.empty((rows, n, 3, 3))
    for t in range(rows):
        data.qpos[:] = rec.qpos[t]
        data.mocap_pos[:] = rec.mocap_pos[t]
        data.ctrl[:] = rec.ctrl[t]
        mujoco.mj_kinematics(model, data)  # what the simulation leaves after every step
        mujoco.mj_camlight(model, data)
        xpos[t] = data.cam_xpos[cams]
        xmat[t] = data.cam_xmat[cams].reshape(n, 3, 3)
    pos = rec.mocap_pos[:, mocap]
    pan_tilt = np.stack([rec.qpos[:, pan], rec.qpos[:, tilt]], axis=-1)
    estimate = error = None
    if cfg.detector != "none":
        rng = reconstruction.detector_rng(rec.seed, 0)
        estimate = np.full((rows, m, 3), np.nan)
        renderer = None
        if cfg.detector == "render":  # the centroid of the target's pixels, as the env's
            from amot_mj.drawing.offscreen import make_renderer, scene_option

            renderer = make_renderer(model, cfg.render_height, cfg.render_width)
            geoms = [model.geom(t).id for t in rec.target_names]
            opt = scene_option()
        try:
            for t in range(rows):
                P = reconstruction.projection_matrices(cfg, xpos[t], xmat[t].reshape(n, 9))
                covered = rec.coverage_matrix[t]
                if renderer is not None:
                    data.qpos[:] = rec.qpos[t]
                    data.mocap_pos[:] = rec.mocap_pos[t]
                    mujoco.mj_kinematics(model, data)
                    mujoco.mj_camlight(model, data)
                    uv = reconstruction.detect_render(renderer, data, cams, geoms, covered, opt)
                else:
                    uv = reconstruction.detect_projection(P, pos[t], covered,
                                                          cfg.detector_noise_px, rng)
                estimate[t] = reconstruction.reconstruct(P, uv)
        finally:
            if renderer is not None:
                renderer.close()
        error = reconstruction.errors(estimate, pos)
    dt = cfg.timestep * cfg.substeps
    return EpisodeArrays(xpos, xmat, pan_tilt, pos, estimate, error, np.arange(rows) * dt)
