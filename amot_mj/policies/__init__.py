"""Policies behind one interface (`Policy`), and `make_policy` to build them by name.

The names load on first use (PEP 562), so that a loader of one module (``amot_mj.policies.io``
reading a policy file) imports neither the environments nor the other policies."""

import importlib

_LAZY = {"ScriptedExecutor": "amot_mj.control", "ExecutorPolicy": "amot_mj.policies.base",
         "Policy": "amot_mj.policies.base", "Fixed": "amot_mj.policies.fixed",
         "Greedy": "amot_mj.policies.greedy", "Oracle": "amot_mj.policies.oracle",
         "OracleSolver": "amot_mj.policies.oracle", "METHODS": "amot_mj.policies.registry",
         "make_policy": "amot_mj.policies.registry"}

__all__ = ["METHODS", "ExecutorPolicy", "Fixed", "Greedy", "Oracle", "OracleSolver", "Policy",
           "ScriptedExecutor", "make_policy"]


def __getattr__(name: str):
    if name in _LAZY:
        return getattr(importlib.import_module(_LAZY[name]), name)
    raise AttributeError(f"module 'amot_mj.policies' has no attribute {name!r}")


def __dir__():
    return sorted(set(globals()) | set(_LAZY))
