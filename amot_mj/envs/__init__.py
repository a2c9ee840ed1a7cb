"""The environments: ExecutorEnv and CoordinatorEnv (Gymnasium), MultiCameraEnv (PettingZoo)."""

import gymnasium as gym

from amot_mj.envs.coordinator import CoordinatorEnv, coordinator_reward
from amot_mj.envs.executor import ExecutorEnv, executor_reward
from amot_mj.envs.multi_camera import MultiCameraEnv

__all__ = ["CoordinatorEnv", "ExecutorEnv", "MultiCameraEnv", "coordinator_reward",
           "executor_reward"]


def _register() -> None:
    if "amot_mj/Executor-v0" in gym.registry:
        return
    gym.register("amot_mj/Executor-v0", entry_point="amot_mj.envs.executor:ExecutorEnv",
                 max_episode_steps=None)
    gym.register("amot_mj/Coordinator-v0", entry_point="amot_mj.envs.coordinator:CoordinatorEnv",
                 max_episode_steps=None)


_register()
