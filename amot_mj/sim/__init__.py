"""MuJoCo side: the arena builder (dm_control.mjcf) and the simulation (servos, targets, state)."""

from amot_mj.sim.arena import build_arena, camera_name, home_pose
from amot_mj.sim.simulation import Simulation

__all__ = ["Simulation", "build_arena", "camera_name", "home_pose"]
