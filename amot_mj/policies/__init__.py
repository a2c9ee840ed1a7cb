"""Policies behind one interface (`Policy`), and `make_policy` to build them by name."""

from amot_mj.control import ScriptedExecutor
from amot_mj.policies.base import ExecutorPolicy, Policy
from amot_mj.policies.fixed import Fixed
from amot_mj.policies.greedy import Greedy
from amot_mj.policies.oracle import Oracle, OracleSolver
from amot_mj.policies.registry import METHODS, make_policy

__all__ = ["METHODS", "ExecutorPolicy", "Fixed", "Greedy", "Oracle", "OracleSolver", "Policy",
           "ScriptedExecutor", "make_policy"]
