"""The World: E worlds of one arena, with the control step, the reset and the sensing written once.

A World holds every world's state as arrays with a leading world axis: the setpoint grid
``grid`` (E, n, 2), the waypoints (E, m, 2), the control step ``t`` (E,), each world's home tilt
(E, n), the cameras and targets present, and its random generator. Physics and the random draws
sit behind a small interface: `amot_mj.sim.host` (one ``MjModel`` / ``MjData`` pair a world,
stepped in a loop on the CPU; NumPy generators) or `amot_mj.sim.warp` (MuJoCo Warp); the World
never touches MuJoCo itself. A single simulation is a World of one (`amot_mj.sim.simulation.Simulation` is a
view of one row of a World), and `World.join` puts the simulations of many environments into one
World that steps and senses them together, with the very numbers each computes alone.

Every operation takes ``rows``, a slice of the worlds it acts on (all by default): a simulation
steps its own row, a vector environment all of them.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from amot_mj.config import Config
from amot_mj.encoding import STAY
from amot_mj.errors import ConfigError, PhysicsError
from amot_mj.sim.arena import home_pose
from amot_mj.sim.core import Geometry, any_true, clip_setpoints, observe_state, walk_targets
from amot_mj.sim.host import ALL, HostDraws, HostPhysics
from amot_mj.text import plural

__all__ = ["World"]


def draw_failures(rngs, worlds, present: np.ndarray, steps: np.ndarray, count: int,
                  episode_steps: int) -> np.ndarray:
    """``count`` distinct cameras of each world fail, each at a control step uniform in
    1..episode_steps - 1 (that step replaces the one ``camera_failure_rate`` drew for it).

    Args:
        rngs: The worlds' generators (`HostDraws.rngs`), drawn from after the reset's others.
        worlds: The indices of the W worlds that draw.
        present: (W, n) bool, the cameras of each world's layout.
        steps: (W, n) the failure steps already drawn from ``camera_failure_rate``.
        count: Cameras that fail per episode (fewer where fewer are present).
        episode_steps: The episode's length in control steps.

    Returns:
        (W, n) int64 failure steps.
    """
    out = np.array(steps, dtype=np.int64, copy=True)
    for k, w in enumerate(worlds):
        rng = rngs[int(w)]
        cams = np.flatnonzero(present[k])
        chosen = rng.choice(cams, size=min(count, len(cams)), replace=False)
        at = rng.integers(1, max(episode_steps, 2), size=len(chosen))
        out[k, chosen] = at
    return out


class World:
    """E worlds of one arena (see the module doc): ``reset(worlds, init, target_xy, rngs)``,
    ``step(actions, rows)``, ``observe(rows)``, ``set_layout(w, layout)``. Build one with
    `World.join` from simulations, or through `Simulation` (a World of one).

    Args:
        cfg: The config every world shares.
        index: The arena's `amot_mj.sim.simulation.ArenaIndex` (its n cameras, m targets,
            action steps and joint ranges on the grid).
        physics: The worlds' physics, `HostPhysics` or `WarpPhysics`; its ``E`` is the number
            of worlds.
        home_tilt: (E, n) each camera's home tilt on the grid.
        draws: The worlds' random draws, `HostDraws` or `DeviceDraws`; None: `HostDraws`.
    """

    # the per-world arrays (leading axis E): the state, and the drawn event steps
    STATE = ("grid", "waypoints", "t", "home_tilt", "cams", "targets", "layout_cams",
             "layout_targets")
    EVENT_STATE = ("fail_step", "leave_step", "enter_step", "enter_xy", "enter_way")

    def __init__(self, cfg: Config, index, physics, home_tilt, draws=None):
        self.cfg, self.index, self.physics = cfg, index, physics
        E, n, m = physics.E, index.n, index.m
        self.E, self.xp = E, physics.xp
        self.draws = HostDraws(cfg, E) if draws is None else draws
        arr = physics.array
        self.home_tilt = arr(np.array(home_tilt, dtype=np.int64).reshape(E, n))
        self.grid = arr(np.zeros((E, n, 2), dtype=np.int64))  # pan, tilt setpoints on the grid
        self.grid[:, :, 1] = self.home_tilt
        self.waypoints = arr(np.zeros((E, m, 2)))
        self.t = arr(np.zeros(E, dtype=np.int64))
        # who is there: cameras (E, n) that sense and move, targets (E, m) that walk and count
        self.cams = arr(np.ones((E, n), dtype=bool))
        self.targets = arr(np.ones((E, m), dtype=bool))
        # the layouts' own (a reset restores them after an episode's events)
        self.layout_cams = arr(np.ones((E, n), dtype=bool))
        self.layout_targets = arr(np.ones((E, m), dtype=bool))
        self.events = cfg.events
        self.full = not self.events  # every camera and target present always: no masks applied
        if self.events:  # each world's event steps, drawn at reset (never: the largest int64)
            never = np.iinfo(np.int64).max
            self.fail_step = arr(np.full((E, n), never))
            self.leave_step = arr(np.full((E, m), never))
            self.enter_step = arr(np.full((E, m), never))
            self.enter_xy, self.enter_way = arr(np.zeros((E, m, 2))), arr(np.zeros((E, m, 2)))
        self._steps, self._lo, self._hi = (arr(np.asarray(a, dtype=np.int64)) for a in
                                           (index.action_steps, index.grid_lo, index.grid_hi))

    @classmethod
    def join(cls, sims: Sequence) -> World:
        """One World over simulations of one arena, each re-pointed to its row.

        Stepping the World steps them all, and each stays usable alone; each keeps its state
        and generator as they are.

        Args:
            sims: `amot_mj.sim.simulation.Simulation` copies of one arena (the same config,
                cameras and targets).

        Returns:
            The World, with ``sims[k]`` as its row k.

        Raises:
            ValueError: ``sims`` is empty, or its simulations are not copies of one arena.
        """
        if not sims:
            raise ValueError("World.join needs at least one simulation")
        first = sims[0]
        for s in sims:
            if s.cfg != first.cfg or s.n != first.n or s.m != first.m:
                raise ValueError("World.join's simulations must share one config, cameras and "
                                 "targets (copies of one arena)")
        physics = HostPhysics(first.index, [s.model for s in sims], [s.data for s in sims])
        world = cls(first.cfg, first.index, physics, np.stack([s.home_tilt for s in sims]))
        for k, s in enumerate(sims):  # each simulation's row, state and generator as they are
            src, row = s.world, s.row.start
            for name in world.STATE + (world.EVENT_STATE if world.events else ()):
                getattr(world, name)[k] = getattr(src, name)[row]
            world.draws.rngs[k] = src.draws.rngs[row]
            world.full &= src.full
            s.attach(world, k)
        return world

    # ---- layouts ----
    def set_mount(self, w: int, i: int, xy) -> None:
        """Mount camera i of world ``w`` at the boundary point ``xy``; its home pose follows.

        Args:
            w: The world's index.
            i: The camera's index.
            xy: The mount's (x, y) ground position in metres; the rig stands at
                ``camera_height``.
        """
        yaw, tilt = home_pose(self.cfg, xy)
        self.physics.set_mount(w, i, (xy[0], xy[1], self.cfg.camera_height), yaw)
        self.home_tilt[w, i] = tilt

    def set_layout(self, w: int, layout) -> None:
        """World ``w`` takes ``layout`` (`amot_mj.layouts.Layout`): its first n cameras at the
        layout's mounts, its first m targets present, the rest parked and masked (every
        sensing, walk and metric then skips them). Takes effect at the next `reset`.

        Args:
            w: The world's index.
            layout: The `amot_mj.layouts.Layout`: n mounts and m targets, each at most the
                World's.

        Raises:
            ConfigError: The layout does not fit the World's cameras and targets, or its number
                of mounts is not its n.
        """
        ix = self.index
        if not (1 <= layout.n <= ix.n and 1 <= layout.m <= ix.m
                and len(layout.mounts) == layout.n):
            raise ConfigError(f"layout n={layout.n}, m={layout.m} with "
                              f"{plural(len(layout.mounts), 'mount')} does not fit this World of "
                              f"{plural(ix.n, 'camera')} and {plural(ix.m, 'target')}")
        for i, xy in enumerate(layout.mounts):
            self.set_mount(w, i, xy)
        self.layout_cams[w] = False
        self.layout_cams[w, :layout.n] = True
        self.layout_targets[w] = False
        self.layout_targets[w, :layout.m] = True
        self.cams[w], self.targets[w] = self.layout_cams[w], self.layout_targets[w]
        self.full = False

    def park(self) -> float:
        """Where absent targets wait, on both ground axes: one arena size outside the arena.

        Returns:
            The coordinate in metres (``-arena_size``) for x and y alike.
        """
        return -self.cfg.arena_size

    # ---- episodes ----
    def reset(self, worlds, init: str = "home", target_xy=None, rngs=None) -> None:
        """Start new episodes in some worlds: targets, their first waypoints, camera poses.

        Args:
            worlds: The indices of the worlds to reset.
            init: ``"home"`` (cameras at their home poses) or ``"random"`` (a random grid pose).
            target_xy: (W, m, 2) the targets' start points; None: uniform in the arena (inside
                the margin).
            rngs: The worlds' new generators, one per world (host draws); None: each goes on
                with its own.

        Raises:
            ValueError: ``init`` is neither ``"home"`` nor ``"random"``.
        """
        ix = self.index
        if init not in ("home", "random"):
            raise ValueError(f"init={init!r} is not 'home' or 'random'")
        if rngs is not None:
            for w, rng in zip(worlds, rngs, strict=True):
                self.draws.rngs[w] = rng
        if not self.full:  # the layout's cameras and targets, whatever the last episode's events
            self.cams[worlds], self.targets[worlds] = (self.layout_cams[worlds],
                                                       self.layout_targets[worlds])
        xy = self.draws.points(worlds, ix.m)
        if target_xy is not None:
            xy = target_xy
        self.waypoints[worlds] = self.draws.points(worlds, ix.m)
        if not self.full:  # absent targets wait outside the arena, at their waypoint
            absent = ~self.targets[worlds][..., None]
            xy = self.xp.where(absent, self.park(), xy)
            self.waypoints[worlds] = self.xp.where(absent, self.park(), self.waypoints[worlds])
        if init == "home":
            grid = self.xp.zeros_like(self.grid[worlds])
            grid[:, :, 1] = self.home_tilt[worlds]
        else:
            grid = self.draws.grid_pose(worlds, self._lo, self._hi, ix.n)
        self.grid[worlds] = grid
        self.physics.place(worlds, grid * ix.step_rad, xy, ix.z_target)
        self.t[worlds] = 0
        if self.events:
            cfg = self.cfg
            (self.fail_step[worlds], self.leave_step[worlds], self.enter_step[worlds],
             self.enter_xy[worlds], self.enter_way[worlds]) = self.draws.events(
                worlds, ix.n, ix.m, (cfg.camera_failure_rate, cfg.target_leave_rate,
                                     cfg.target_enter_rate))
            if cfg.camera_failures:  # drawn after the rest: the other draws stay as they were
                self.fail_step[worlds] = draw_failures(
                    self.draws.rngs, worlds, self.cams[worlds], self.fail_step[worlds],
                    cfg.camera_failures, cfg.episode_steps)

    # ---- the control step ----
    def step(self, actions, rows: slice = ALL):
        """One control step of the worlds in ``rows``.

        Each camera's setpoint moves one grid step per axis (clipped to the joint ranges), the
        targets walk (arrivals draw their next waypoints), the servos run ``cfg.substeps``
        physics steps.

        Args:
            actions: (E', n) validated integer actions in 0..8.
            rows: The worlds stepped (default: all).

        Returns:
            (E', n) the number of axes whose setpoint moved.

        Raises:
            PhysicsError: MuJoCo warned.
        """
        grid, xp, physics = self.grid[rows], self.xp, self.physics
        if not self.full:  # absent and failed cameras hold still
            actions = xp.where(self.cams[rows], actions, STAY)
        steps = self._steps.take(actions, axis=0) if xp is np else self._steps[actions]
        new, moved = clip_setpoints(grid, steps, self._lo, self._hi, xp=xp)
        grid[...] = new
        way = self.waypoints[rows]
        xy, arrived = walk_targets(physics.target_xy(rows), way, self.cfg.target_speed, xp=xp)
        if arrived is not None:
            if not self.full:  # absent targets stand at their waypoint: they never draw
                arrived = arrived & self.targets[rows]
            if any_true(arrived, xp):
                self.draws.redraw(way, arrived, physics.worlds(rows)[0])
        unstable = physics.step(self.cfg.substeps, rows, new, xy)
        if unstable:
            self._raise_unstable(unstable[0])
        t = self.t[rows]  # a view: rows is a slice
        t += 1
        if self.events:
            self._events(rows)
        return moved

    def _events(self, rows: slice) -> None:
        """The events of the step just run: cameras fail (they hold still and sense nothing),
        targets present at the reset leave (parked outside), free slots' targets enter (at their
        drawn point, toward their drawn waypoint). Each camera and target has one event at most."""
        t = self.t[rows][:, None]
        cams, targets, start = self.cams[rows], self.targets[rows], self.layout_targets[rows]
        cams &= self.fail_step[rows] != t
        leave = start & targets & (self.leave_step[rows] == t)
        enter = ~start & (self.enter_step[rows] == t)
        if not (leave.any() or enter.any()):
            return
        targets[leave], targets[enter] = False, True
        xy, way = self.physics.target_xy(rows), self.waypoints[rows]
        xy[leave], way[leave] = self.park(), self.park()
        xy[enter], way[enter] = self.enter_xy[rows][enter], self.enter_way[rows][enter]
        self.physics.set_target_xy(xy, rows)

    def _raise_unstable(self, w: int) -> None:
        cfg = self.cfg
        raise PhysicsError(
            f"MuJoCo reported {self.physics.warnings(w)} at control step {self.t[w] + 1}: the "
            f"simulation is unstable and MuJoCo reset its state. Settings: "
            f"timestep={cfg.timestep}, servo_kp={cfg.servo_kp}, substeps={cfg.substeps}. Fix: "
            "lower timestep or servo_kp (servo_kp * timestep^2 / 0.0433 must stay well below "
            "10), and reset().")

    # ---- sensing ----
    def observe(self, rows: slice = ALL) -> Geometry:
        """Sense the worlds in ``rows`` (line of sight where there are occluders).

        Args:
            rows: The worlds sensed (default: all).

        Returns:
            Their `Geometry`: (E', n, m) angles, distances and coverage, (E', n, n, m)
            triangulation angles and (E',) metrics.
        """
        xpos, xmat, pos = self.physics.frames(rows)
        visible = self.physics.line_of_sight(rows, xpos, pos)
        present = None if self.full else (self.cams[rows], self.targets[rows])
        return observe_state(self.cfg, xpos, xmat, pos, visible, present)

    def observe_world(self, w: int) -> Geometry:
        """World ``w``'s `Geometry` without the world axis, its metrics floats: what `observe`
        gives for it (the same sensing core on the same values), with less overhead for one.

        Args:
            w: The world's index.

        Returns:
            Its `Geometry`: (n, m) angles, distances and coverage, (n, n, m) triangulation
            angles and the step metrics as floats.
        """
        xpos, xmat, pos = self.physics.world_frames(w)
        visible = None
        if self.physics.occluded:
            visible = self.physics.line_of_sight(slice(w, w + 1), xpos[None], pos[None])[0]
        present = None if self.full else (self.cams[w], self.targets[w])
        return observe_state(self.cfg, xpos, xmat, pos, visible, present)
