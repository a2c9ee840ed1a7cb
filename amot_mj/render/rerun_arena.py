"""The arena's static geoms (floor, curbs, occluders) as Rerun archetypes, for
`amot_mj.render.rerun` (which passes the ``rerun`` module in: this one imports no Rerun)."""

from __future__ import annotations

import numpy as np

__all__ = ["log_static_arena"]


def log_static_arena(rr, stream, rec) -> None:
    """The geoms welded to the world (floor, curbs, occluders) as boxes and cylinders."""
    import mujoco

    from amot_mj.sim.arena import OCCLUDER_GROUP

    model = mujoco.MjModel.from_xml_string(rec.xml)
    data = mujoco.MjData(model)
    mujoco.mj_kinematics(model, data)
    G = mujoco.mjtGeom
    for g in range(model.ngeom):
        if model.body_weldid[model.geom_bodyid[g]] != 0:
            continue  # moving (rig parts, targets): the frustums and points show those
        name = model.geom(g).name or f"geom{g}"
        color = _geom_rgb(model, g)
        quat = np.empty(4)
        mujoco.mju_mat2Quat(quat, data.geom_xmat[g])
        xyzw = [quat[1], quat[2], quat[3], quat[0]]
        centre, size, kind = data.geom_xpos[g], model.geom_size[g], model.geom_type[g]
        path = ("/world/arena/occluders/" if model.geom_group[g] == OCCLUDER_GROUP
                else "/world/arena/") + name
        if kind == G.mjGEOM_PLANE:
            half = [size[0], size[1], 0.01]
            arch = rr.Boxes3D(centers=[centre - [0, 0, 0.01]], half_sizes=[half],
                              quaternions=[xyzw], colors=[color], fill_mode="solid")
        elif kind == G.mjGEOM_BOX:
            arch = rr.Boxes3D(centers=[centre], half_sizes=[size], quaternions=[xyzw],
                              colors=[color], fill_mode="solid")
        elif kind == G.mjGEOM_CYLINDER:
            arch = rr.Cylinders3D(centers=[centre], lengths=[2 * size[1]], radii=[size[0]],
                                  quaternions=[xyzw], colors=[color], fill_mode="solid")
        elif kind == G.mjGEOM_SPHERE:
            arch = rr.Ellipsoids3D(centers=[centre], half_sizes=[[size[0]] * 3], colors=[color],
                                   fill_mode="solid")
        elif kind == G.mjGEOM_CAPSULE:
            axis = data.geom_xmat[g].reshape(3, 3)[:, 2]
            arch = rr.Capsules3D(translations=[centre - axis * size[1]], lengths=[2 * size[1]],
                                 radii=[size[0]], quaternions=[xyzw], colors=[color])
        else:
            continue
        stream.log(path, arch, static=True)


def _geom_rgb(model, g: int) -> np.ndarray:
    """The geom's colour: its material's (times the mean of its texture, as a checker floor
    looks from afar), else its own rgba."""
    import mujoco

    mat = model.geom_matid[g]
    if mat < 0:
        return (np.clip(model.geom_rgba[g, :3], 0, 1) * 255).astype(np.uint8)
    rgb = np.clip(model.mat_rgba[mat, :3], 0, 1)
    tex = model.mat_texid[mat, int(mujoco.mjtTextureRole.mjTEXROLE_RGB)]
    if tex >= 0 and model.tex_nchannel[tex] >= 3:
        size = model.tex_height[tex] * model.tex_width[tex] * model.tex_nchannel[tex]
        pix = model.tex_data[model.tex_adr[tex]:model.tex_adr[tex] + size]
        rgb = rgb * pix.reshape(-1, model.tex_nchannel[tex])[:, :3].mean(axis=0) / 255
    return (rgb * 255).astype(np.uint8)
