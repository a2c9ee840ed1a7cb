"""The SB3 policy of a run: its class (`policy_class`: the MLP, the pairwise coordinator or the
layout-free entity coordinator) and its ``policy_kwargs`` (`policy_kwargs`)."""

from __future__ import annotations

import torch
from stable_baselines3 import DQN, PPO

__all__ = ["ALGOS", "policy_class", "policy_kwargs"]

ALGOS = {"ppo": PPO, "dqn": DQN}


def policy_kwargs(hyper: dict) -> dict:
    """SB3 ``policy_kwargs`` from the run's hyperparameters.

    Args:
        hyper: The run's hyperparameters: ``activation`` (``"tanh"``, the default, or
            ``"relu"``), and ``policy`` ``"pairwise"`` with ``n_cameras``, ``n_targets``,
            ``hidden``, ``row_context``, ``range_mask``, or ``"entity"`` (the layout-free
            coordinator) with ``n_cameras``, ``n_targets``, ``hidden``, ``blocks``, ``heads``, ``pooling``,
            else ``net_arch`` (default [64, 64]).

    Returns:
        ``activation_fn`` and either the structured coordinator's settings or the MLP's
        ``net_arch``.
    """
    act = {"tanh": torch.nn.Tanh, "relu": torch.nn.ReLU}[hyper.get("activation", "tanh")]
    if hyper.get("policy") == "entity":
        return dict(activation_fn=act, n_cameras=hyper["n_cameras"], n_targets=hyper["n_targets"],
                    hidden=hyper.get("hidden", 64), blocks=hyper.get("blocks", 2),
                    heads=hyper.get("heads", 4), pooling=hyper.get("pooling", "meanmax"))
    if hyper.get("policy") == "pairwise":
        return dict(activation_fn=act, n_cameras=hyper["n_cameras"], n_targets=hyper["n_targets"],
                    hidden=hyper.get("hidden", 64), row_context=hyper.get("row_context", False),
                    range_mask=hyper.get("range_mask"))
    return dict(net_arch=list(hyper.get("net_arch", [64, 64])), activation_fn=act)


def policy_class(algo: str, hyper: dict):
    """The SB3 policy class of a run.

    Args:
        algo: ``"ppo"`` or ``"dqn"``.
        hyper: The run's hyperparameters; ``policy`` ``"pairwise"`` selects the pairwise
            coordinator, ``"entity"`` the layout-free one.

    Returns:
        `PairwiseCoordinatorPolicy`, `EntityCoordinatorPolicy`, or the algorithm's
        ``MlpPolicy`` class.
    """
    if hyper.get("policy") == "entity":
        from amot_mj.policies.entity import EntityCoordinatorPolicy

        return EntityCoordinatorPolicy
    if hyper.get("policy") == "pairwise":
        from amot_mj.policies.structured import PairwiseCoordinatorPolicy

        return PairwiseCoordinatorPolicy
    return ALGOS[algo].policy_aliases["MlpPolicy"]
