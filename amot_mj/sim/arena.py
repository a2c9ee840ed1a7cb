"""Compose the arena for a config from assets/arena.xml and assets/rig.xml with dm_control.mjcf.

Names in the compiled model (mjcf prefixes everything of rig i with ``rig{i}/``):

================  =======================  ==========================================
element           name                     note
================  =======================  ==========================================
camera i          ``rig{i}/cam{i}``        the pan-tilt camera; ``overview`` sees all
pan joint i       ``rig{i}/pan``           hinge about world z, relative to home yaw
tilt joint i      ``rig{i}/tilt``          elevation of the optical axis (+ up)
actuators         ``rig{i}/pan``, ``rig{i}/tilt``  position servos
target j          body and geom ``target{j}``   a mocap body at the capsule centre
occluder k        geom ``occluder{k}``     static box / cylinder, geom group OCCLUDER_GROUP
================  =======================  ==========================================
"""

from __future__ import annotations

import math

import numpy as np

from amot_mj._gl import import_dm_control
from amot_mj.assets import assets_dir
from amot_mj.config import Config

mjcf = import_dm_control("mjcf")

JOINT_MARGIN = math.radians(1.0)
OCCLUDER_GROUP = 3  # the only geom group the line-of-sight rays test


def camera_name(i: int) -> str:
    """The MuJoCo name of camera ``i``: ``"rig<i>/cam<i>"``.

    Args:
        i: The camera's index, 0 to n - 1.

    Returns:
        The camera's name in the compiled model.
    """
    return f"rig{i}/cam{i}"


def target_centre_height(cfg: Config) -> float:
    """Height in metres of a target's centre above the floor (half its height).

    Args:
        cfg: The config whose ``target_height`` (m) sets it.

    Returns:
        The centre's height in metres.
    """
    return cfg.target_height / 2


def home_pose(cfg: Config, mount_xy) -> tuple[float, int]:
    """(home yaw in radians, home tilt as an index on the step grid) for a mount.

    Home looks at the arena centre: the yaw exactly, the tilt rounded to the grid and clipped.

    Args:
        cfg: The config: arena size, camera and target heights, step and tilt range.
        mount_xy: The mount's (x, y) ground position in metres.

    Returns:
        The home yaw in radians (world frame) and the home tilt as an integer index on the
        ``step_deg`` grid, clipped to ``tilt_range_deg``.
    """
    x, y = mount_xy
    c = cfg.arena_size / 2
    yaw = math.atan2(c - y, c - x)
    depression = math.degrees(math.atan2(cfg.camera_height - target_centre_height(cfg),
                                         math.hypot(c - x, c - y)))
    lo, hi = (round(v / cfg.step_deg) for v in cfg.tilt_range_deg)
    return yaw, int(np.clip(round(-depression / cfg.step_deg), lo, hi))


def floor_grid_spacing(arena_size: float) -> float:
    """Render-grid spacing of the floor plane: 20 x 20 quads whatever the arena's size.

    Args:
        arena_size: The arena's side in metres.

    Returns:
        The spacing in metres (``arena_size / 20``).
    """
    return arena_size / 20


def build_arena(cfg: Config, mounts=None, n_targets: int | None = None) -> mjcf.RootElement:
    """The arena MJCF for `cfg` (or for the given mounts / number of targets).

    Args:
        cfg: The config: arena, cameras, servos, occluders and targets.
        mounts: (x, y) ground positions in metres, one per camera; None: ``cfg.mounts``.
        n_targets: The number of target bodies to add; None: ``cfg.n_targets``.

    Returns:
        The uncompiled MJCF root, named as in the module's table.
    """
    mounts = cfg.mounts if mounts is None else mounts
    n_targets = cfg.n_targets if n_targets is None else n_targets
    root_dir = assets_dir()
    arena = mjcf.from_path(str(root_dir / "arena.xml"))
    arena.option.timestep = cfg.timestep
    s = cfg.arena_size
    arena.statistic.extent = s
    arena.statistic.center = [s / 2, s / 2, cfg.camera_height / 2]
    floor = arena.find("geom", "floor")
    # The third size is the spacing of the grid the plane is drawn with (rendering only):
    # 0.1 m on a 100 m floor drew 10^6 quads per view, about 8 ms of every camera view in
    # Mesa's llvmpipe (4x the rest of the view); s / 20 draws 400, and the pictures differ by
    # at most 1/255 on 0.02% of the pixels (measured).
    floor.size = [s / 2, s / 2, floor_grid_spacing(s)]
    floor.pos = [s / 2, s / 2, 0]
    for name, pos, size in [("curb_s", (s / 2, -0.25), (s / 2 + 0.5, 0.25)),
                            ("curb_n", (s / 2, s + 0.25), (s / 2 + 0.5, 0.25)),
                            ("curb_w", (-0.25, s / 2), (0.25, s / 2 + 0.5)),
                            ("curb_e", (s + 0.25, s / 2), (0.25, s / 2 + 0.5))]:
        g = arena.find("geom", name)
        g.pos = [pos[0], pos[1], 0.25]
        g.size = [size[0], size[1], 0.25]
    centre = arena.worldbody.add("body", name="arena_centre", pos=[s / 2, s / 2, 0])
    arena.worldbody.add("camera", name="overview", mode="targetbody", target=centre,
                        pos=[-0.12 * s, -0.32 * s, 0.78 * s], fovy=62)
    pan_lo, pan_hi = (math.radians(v) for v in cfg.pan_range_deg)
    tilt_lo, tilt_hi = (math.radians(v) for v in cfg.tilt_range_deg)
    for i, (x, y) in enumerate(mounts):
        rig = mjcf.from_path(str(root_dir / "rig.xml"))
        rig.model = f"rig{i}"
        rig.find("camera", "cam").name = f"cam{i}"
        rig.find("camera", f"cam{i}").fovy = cfg.fovy_deg
        # The hard joint limit sits JOINT_MARGIN beyond the servo's range, so the limit
        # constraint never fights the servo; setpoints are clipped to the configured range.
        rig.find("joint", "pan").range = [pan_lo - JOINT_MARGIN, pan_hi + JOINT_MARGIN]
        rig.find("joint", "tilt").range = [tilt_lo - JOINT_MARGIN, tilt_hi + JOINT_MARGIN]
        rig.find("actuator", "pan").ctrlrange = [pan_lo, pan_hi]
        rig.find("actuator", "tilt").ctrlrange = [tilt_lo, tilt_hi]
        rig.default.default["rig"].position.kp = cfg.servo_kp
        yaw, _ = home_pose(cfg, (x, y))
        site = arena.worldbody.add("site", name=f"mount{i}", pos=[x, y, cfg.camera_height],
                                   euler=[0, 0, yaw], size=[0.3], group=4)
        site.attach(rig)
    for k, (kind, x, y, a, b, h) in enumerate(cfg.occluders):
        arena.worldbody.add("geom", name=f"occluder{k}", type="box" if kind == "box" else "cylinder",
                            pos=[x, y, h / 2], size=[a, b, h / 2] if kind == "box" else [a, h / 2],
                            group=OCCLUDER_GROUP, contype=0, conaffinity=0,
                            rgba=[0.55, 0.52, 0.48, 1.0])
    half = max(cfg.target_height / 2 - cfg.target_radius, 1e-3)
    for j in range(n_targets):
        body = arena.worldbody.add("body", name=f"target{j}", mocap=True,
                                   pos=[s / 2, s / 2, target_centre_height(cfg)])
        body.add("geom", name=f"target{j}", dclass=arena.default.default["target"],
                 size=[cfg.target_radius, half])
    return arena
