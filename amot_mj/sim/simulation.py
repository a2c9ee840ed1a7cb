"""The simulation: one compiled arena, as a row of a `amot_mj.sim.world.World`.

`ArenaIndex` looks the arena's names up once (cameras, joints, actuators, mocap targets, limits
on the step grid). `Simulation` compiles an arena and is the view of one world of a World: its
state (setpoints, waypoints, control step) lives in the World's arrays, and its `step`, `reset`
and `observe` are the World's, on its own row. Standing alone it is a World of one;
`World.join` puts many simulations into one World without copying their MuJoCo data. All
randomness comes from the generator passed to `reset`.
"""

from __future__ import annotations

import math

import mujoco
import numpy as np

from amot_mj.config import Config
from amot_mj.encoding import N_ACTIONS, decode_actions
from amot_mj.layouts import perimeter_mounts
from amot_mj.sim.arena import build_arena, camera_name, home_pose, target_centre_height
from amot_mj.sim.core import Geometry
from amot_mj.sim.host import HostPhysics, line_of_sight
from amot_mj.sim.world import World

__all__ = ["ArenaIndex", "Simulation"]


class ArenaIndex:
    """The names of a compiled arena, looked up once: camera, joint, actuator, mocap and geom
    ids, the joint limits on the step grid and the action table. Every world of a World shares
    it (they are copies of one arena).

    Args:
        cfg: The config the arena was built from (step, joint ranges, occluders, targets).
        model: The compiled arena (`amot_mj.sim.arena.build_arena`).
        n: The number of camera rigs in the model.
        m: The number of targets in the model.
    """

    def __init__(self, cfg: Config, model: mujoco.MjModel, n: int, m: int):
        self.n, self.m = n, m
        self.cam_ids = np.array([model.camera(camera_name(i)).id for i in range(n)])
        self.pan_qadr = np.array([model.joint(f"rig{i}/pan").qposadr[0] for i in range(n)])
        self.tilt_qadr = np.array([model.joint(f"rig{i}/tilt").qposadr[0] for i in range(n)])
        self.pan_act = np.array([model.actuator(f"rig{i}/pan").id for i in range(n)])
        self.tilt_act = np.array([model.actuator(f"rig{i}/tilt").id for i in range(n)])
        self.ctrl_idx = np.stack([self.pan_act, self.tilt_act], axis=-1).ravel()
        self.mocap_ids = np.array([model.body(f"target{j}").mocapid[0] for j in range(m)])
        # targets are the only mocap bodies, in order: a slice is a view, fancy indexing a copy
        if np.array_equal(self.mocap_ids, np.arange(m)) and model.nmocap == m:
            self.mocap_ids = slice(0, m)
        self.target_geom_ids = np.array([model.geom(f"target{j}").id for j in range(m)])
        self.mount_body_ids = np.array([model.body(f"rig{i}/").id for i in range(n)])
        self.occluder_geom_ids = np.array([model.geom(f"occluder{k}").id
                                           for k in range(len(cfg.occluders))], dtype=np.int64)
        step = cfg.step_deg
        self.pan_lim = tuple(round(v / step) for v in cfg.pan_range_deg)
        self.tilt_lim = tuple(round(v / step) for v in cfg.tilt_range_deg)
        self.grid_lo = np.array([self.pan_lim[0], self.tilt_lim[0]])  # (pan, tilt) limits
        self.grid_hi = np.array([self.pan_lim[1], self.tilt_lim[1]])
        self.step_rad = math.radians(step)
        self.z_target = target_centre_height(cfg)
        pan_dir, tilt_dir = decode_actions(np.arange(N_ACTIONS))
        self.action_steps = np.stack([pan_dir, tilt_dir], axis=-1)  # action -> (pan, tilt) step


class Simulation:
    """One arena: `reset(rng)`, `step(actions)`, `observe()`; exposes `model` and `data`.

    Args:
        cfg: The config. With a ``layout`` and no ``mounts`` the arena is built for the
            layout's largest capacity, on perimeter mounts.
        mounts: (x, y) ground positions in metres, one per camera; None: ``cfg.mounts``.
        n_targets: The number of targets to build; None: ``cfg.n_targets`` (or the layout's
            largest m).
    """

    def __init__(self, cfg: Config, mounts=None, n_targets: int | None = None):
        self.cfg = cfg
        if cfg.layout is not None and mounts is None:  # built for the largest layout
            n_max, m_max = cfg.layout.capacity
            mounts = perimeter_mounts(n_max, cfg.arena_size)
            n_targets = m_max if n_targets is None else n_targets
        self.mounts = tuple(cfg.mounts if mounts is None else mounts)
        self.n = len(self.mounts)
        self.m = cfg.n_targets if n_targets is None else n_targets
        self.mjcf_model = build_arena(cfg, self.mounts, self.m)
        self.xml = self.mjcf_model.to_xml_string()
        self.model = mujoco.MjModel.from_xml_string(self.xml)
        self.data = mujoco.MjData(self.model)
        self.index = ix = ArenaIndex(cfg, self.model, self.n, self.m)
        for name in ("cam_ids", "pan_qadr", "tilt_qadr", "pan_act", "tilt_act", "mocap_ids",
                     "target_geom_ids", "mount_body_ids", "occluder_geom_ids", "pan_lim",
                     "tilt_lim", "grid_lo", "grid_hi", "step_rad", "z_target", "action_steps"):
            setattr(self, name, getattr(ix, name))
        self.half_fov = cfg.half_fov
        home_tilt = np.array([home_pose(cfg, xy)[1] for xy in self.mounts])
        self._scratch = None  # MjData for pose_frame, made on first use
        self.attach(World(cfg, ix, HostPhysics(ix, [self.model], [self.data]), home_tilt), 0)

    def attach(self, world: World, k: int) -> None:
        """Make this simulation the view of world ``k`` of ``world`` (`World.join` calls it).

        Args:
            world: The `World` whose row it becomes.
            k: The row's index in ``world``.
        """
        self.world, self.row, self._k = world, slice(k, k + 1), k

    # ---- state: views of the World's row ----
    @property
    def grid_idx(self) -> np.ndarray:
        """(n, 2) pan and tilt setpoints as indices on the step grid (a view)."""
        return self.world.grid[self._k]

    @grid_idx.setter
    def grid_idx(self, value) -> None:
        self.world.grid[self._k] = value

    @property
    def pan_idx(self) -> np.ndarray:
        """(n,) pan setpoints as indices on the step grid (a view)."""
        return self.world.grid[self._k, :, 0]

    @pan_idx.setter
    def pan_idx(self, value) -> None:
        self.world.grid[self._k, :, 0] = value

    @property
    def tilt_idx(self) -> np.ndarray:
        """(n,) tilt setpoints as indices on the step grid (a view)."""
        return self.world.grid[self._k, :, 1]

    @tilt_idx.setter
    def tilt_idx(self, value) -> None:
        self.world.grid[self._k, :, 1] = value

    @property
    def waypoints(self) -> np.ndarray:
        """(m, 2) the targets' current waypoints (a view)."""
        return self.world.waypoints[self._k]

    @property
    def home_tilt(self) -> np.ndarray:
        """(n,) each camera's home tilt on the step grid (a view)."""
        return self.world.home_tilt[self._k]

    @property
    def t(self) -> int:
        """Control steps since the last reset."""
        return int(self.world.t[self._k])

    @t.setter
    def t(self, value: int) -> None:
        self.world.t[self._k] = value

    @property
    def cam_xpos(self) -> np.ndarray:
        """(n, 3) world positions of the rig cameras in metres (a copy)."""
        return self.data.cam_xpos[self.cam_ids]

    @property
    def cam_xmat(self) -> np.ndarray:
        """(n, 9) row-major orientations of the rig cameras, as MuJoCo's ``cam_xmat`` (a copy)."""
        return self.data.cam_xmat[self.cam_ids]

    @property
    def target_pos(self) -> np.ndarray:
        """(m, 3) target positions in metres (the mocap bodies)."""
        return self.data.mocap_pos[self.mocap_ids]

    @property
    def joint_angles(self) -> np.ndarray:
        """(n, 2) pan and tilt joint angles in radians."""
        q = self.data.qpos
        return np.stack([q[self.pan_qadr], q[self.tilt_qadr]], axis=-1)

    @property
    def setpoints(self) -> np.ndarray:
        """(n, 2) pan and tilt servo setpoints in radians (on the step grid)."""
        return self.grid_idx * self.step_rad

    # ---- episode ----
    def set_mount(self, i: int, xy) -> None:
        """Move rig i to a new boundary mount (its home yaw follows). Model parameter change.

        Args:
            i: The camera's index.
            xy: The mount's (x, y) ground position in metres, on the arena's boundary.
        """
        x, y = xy
        self.world.set_mount(self._k, i, (x, y))
        mounts = list(self.mounts)
        mounts[i] = (float(x), float(y))
        self.mounts = tuple(mounts)

    def set_layout(self, layout) -> None:
        """Take ``layout`` at the next reset (`World.set_layout`).

        Args:
            layout: The `amot_mj.layouts.Layout`: its n mounts and m targets, at most the
                simulation's own.
        """
        self.world.set_layout(self._k, layout)
        self.mounts = tuple(layout.mounts) + self.mounts[layout.n:]

    @property
    def cams_present(self) -> np.ndarray:
        """(n,) bool: the cameras of the current layout that sense and move (a view)."""
        return self.world.cams[self._k]

    @property
    def targets_present(self) -> np.ndarray:
        """(m,) bool: the targets of the current layout (a view)."""
        return self.world.targets[self._k]

    def reset(self, rng: np.random.Generator, init: str = "home", target_xy=None) -> None:
        """Start a new episode (`World.reset`): targets and their first waypoints, camera poses.

        Args:
            rng: The generator of every draw of the episode (this simulation keeps it).
            init: ``"home"`` (cameras at their home poses) or ``"random"`` (a random grid pose).
            target_xy: (m, 2) the targets' start points in metres; None: uniform in the arena
                (inside the margin).
        """
        if target_xy is not None:
            target_xy = np.asarray(target_xy, dtype=np.float64).reshape(1, self.m, 2)
        self.world.reset([self._k], init, target_xy, rngs=[rng])

    @property
    def episode_over(self) -> bool:
        """``episode_steps`` control steps have run since the last reset."""
        return bool(self.world.t[self._k] >= self.cfg.episode_steps)

    def step(self, actions: np.ndarray) -> np.ndarray:
        """Apply one action per camera, move the targets, run the substeps (`World.step`).

        Args:
            actions: (n,) integer actions in 0..8, validated by the caller.

        Returns:
            (n,) the number of axes whose setpoint moved, per camera (0, 1, 2).

        Raises:
            PhysicsError: MuJoCo warned (the simulation is unstable).
        """
        return self.world.step(actions[None], self.row)[0]

    def pose_frame(self, i: int, pan_idx: int, tilt_idx: int, data=None):
        """(cam_xpos, cam_xmat) of camera i at a grid pose, computed in a scratch MjData.

        Args:
            i: The camera's index.
            pan_idx: The pan setpoint as an index on the step grid.
            tilt_idx: The tilt setpoint as an index on the step grid.
            data: The ``MjData`` to pose and compute in (its other joints as they are); None:
                the simulation's own scratch copy, made on first use.

        Returns:
            Copies of the camera's position (1, 3) in metres and orientation (1, 9), row-major
            as MuJoCo's ``cam_xmat``.
        """
        if data is None:
            if self._scratch is None:
                self._scratch = mujoco.MjData(self.model)
            data = self._scratch
        data.qpos[self.pan_qadr[i]] = pan_idx * self.step_rad
        data.qpos[self.tilt_qadr[i]] = tilt_idx * self.step_rad
        mujoco.mj_kinematics(self.model, data)
        mujoco.mj_camlight(self.model, data)
        c = self.cam_ids[i]
        return data.cam_xpos[c:c + 1].copy(), data.cam_xmat[c:c + 1].copy()

    def line_of_sight(self, target_pos: np.ndarray | None = None,
                      cam_xpos: np.ndarray | None = None) -> np.ndarray | None:
        """Whether the segment from camera i to target j's centre meets no occluder.

        See `line_of_sight`; the rays are cast in the simulation's current MjData.

        Args:
            target_pos: (m, 3) target centres in metres; None: the current ones.
            cam_xpos: (n, 3) camera positions in metres; None: the current ones.

        Returns:
            (n, m) bool, True where nothing occludes; None without occluders (everything
            visible).
        """
        if not len(self.occluder_geom_ids):
            return None
        pos = self.target_pos if target_pos is None else target_pos
        return line_of_sight(self.model, self.data, self.cam_xpos if cam_xpos is None else cam_xpos,
                             pos)

    def observe(self) -> Geometry:
        """The `Geometry` of the current state, `World.observe` of its row.

        Returns:
            The `Geometry`: (n, m) angles, distances and coverage, (n, n, m) triangulation
            angles and the step metrics as floats (with line of sight where there are
            occluders).
        """
        return self.world.observe_world(self._k)
