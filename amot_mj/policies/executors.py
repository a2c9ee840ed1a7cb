"""Executors that need no training (re-exported from `amot_mj.control`, below the envs)."""

from amot_mj.control import ScriptedExecutor, select_assigned, toward

__all__ = ["ScriptedExecutor", "select_assigned", "toward"]
