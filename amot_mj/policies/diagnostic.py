"""Diagnostic hierarchies: known-good assignments over trained or scripted executors.

They say where a gap of the hierarchy lies (issue 9):

* ``hrl-oracle-assign``: every ``coordinator_period`` steps the Oracle's best coverage pattern
  (`OracleSolver`, exact over all grid poses) is the assignment; the trained executors track it.
* ``scripted-oracle-assign``: the same assignment, tracked by the scripted centring tracker
  (`amot_mj.control.ScriptedExecutor`) with K = m (no assigned target dropped).

If the trained executors fall short of the scripted tracker here, the executors are the
bottleneck; if ``scripted-oracle-assign`` beats the trained hierarchy, the coordinator is.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
from gymnasium import spaces

from amot_mj.assets import assets_dir
from amot_mj.control import ScriptedExecutor
from amot_mj.policies.oracle import OracleSolver

DIAGNOSTICS = ("hrl-oracle-assign", "scripted-oracle-assign")


class OracleAssigner:
    """A coordinator with the interface of an SB3 policy (``predict``, spaces) whose assignment is
    the Oracle's best coverage pattern for the current target positions."""

    def __init__(self, env):
        self.env = env
        self.solver = OracleSolver(env.sim)
        self.observation_space = env.state_space
        self.action_space = spaces.MultiBinary(env.sim.n * env.sim.m)

    def predict(self, obs, deterministic: bool = True):
        self.solver.solve(self.env.sim.target_pos.copy())
        return self.solver.last_assignment.reshape(-1).astype(np.int8), None


def make_diagnostic(name: str, env, path=None):
    from amot_mj.policies.hierarchical import ExecutorBank, Hierarchical

    cfg = env.cfg
    if name == "scripted-oracle-assign":
        if path is not None:
            from amot_mj.errors import UsageError

            raise UsageError(f"{name} uses the scripted tracker; drop path={path!r}")
        executors = ScriptedExecutor(cfg.replace(max_executor_targets=cfg.n_targets))
    else:
        folder = Path(path) if path is not None else assets_dir() / "policies" / "executors"
        executors = ExecutorBank.load(folder, cfg, k_max=cfg.n_targets)
    policy = Hierarchical(env, OracleAssigner(env), executors)
    policy.name = name
    return policy
