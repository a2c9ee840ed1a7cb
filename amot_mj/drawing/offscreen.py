"""Offscreen MuJoCo renderers with a clear error when no GL context can be made."""

from __future__ import annotations

import os

import mujoco
import numpy as np

from amot_mj._gl import GL_HELP, GLUnavailableError, import_dm_control

__all__ = ["GL_HELP", "GLUnavailableError", "import_dm_control", "make_renderer"]


def make_renderer(model: mujoco.MjModel, height: int, width: int) -> mujoco.Renderer:
    """A `mujoco.Renderer`, or GLUnavailableError naming the problem and the fix.

    Args:
        model: The model to render; its offscreen buffer bounds the size.
        height: The picture's height in pixels.
        width: The picture's width in pixels.

    Returns:
        The renderer (the caller closes it).

    Raises:
        UsageError: The size exceeds the model's offscreen buffer (``offwidth`` x
            ``offheight``).
        GLUnavailableError: No GL context could be made with the ``MUJOCO_GL`` backend.
    """
    if width > model.vis.global_.offwidth or height > model.vis.global_.offheight:
        from amot_mj.errors import UsageError

        raise UsageError(f"render size {width}x{height} exceeds the model's offscreen buffer "
                         f"{model.vis.global_.offwidth}x{model.vis.global_.offheight}")
    try:
        return mujoco.Renderer(model, height=height, width=width)
    except Exception as err:  # the GL backends raise several types
        raise GLUnavailableError(GL_HELP.format(gl=os.environ.get("MUJOCO_GL"), err=err)) from err


def coarse_planes(model: mujoco.MjModel) -> None:
    """Draw every plane with at most 20 x 20 grid quads (``geom_size[:, 2]``, the render-grid
    spacing; rendering only, and read when a renderer is made): recordings made before the arena
    did so themselves (0.1 m spacing) render 4x faster, with the same picture."""
    from amot_mj.sim.arena import floor_grid_spacing

    planes = model.geom_type == mujoco.mjtGeom.mjGEOM_PLANE
    size = 2 * model.geom_size[planes, :2].max(axis=1)  # geom sizes are half-lengths
    model.geom_size[planes, 2] = np.maximum(model.geom_size[planes, 2], floor_grid_spacing(size))


def scene_option(frustums: bool = False) -> mujoco.MjvOption:
    opt = mujoco.MjvOption()
    opt.geomgroup[:] = 1
    opt.sitegroup[4] = 0
    if frustums:
        opt.flags[mujoco.mjtVisFlag.mjVIS_CAMERA] = True
    return opt


def segmentation_pixels(renderer: mujoco.Renderer, data: mujoco.MjData, camera,
                        geom_ids: np.ndarray) -> np.ndarray:
    """Pixel count of each geom in ``geom_ids`` in ``camera``'s segmentation render."""
    renderer.enable_segmentation_rendering()
    try:
        renderer.update_scene(data, camera=camera, scene_option=scene_option())
        seg = renderer.render()
    finally:
        renderer.disable_segmentation_rendering()
    ids = seg[..., 0][seg[..., 1] == int(mujoco.mjtObj.mjOBJ_GEOM)]
    return np.array([(ids == g).sum() for g in geom_ids])
