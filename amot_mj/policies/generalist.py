"""The generalist hierarchy: the layout-free coordinator (`amot_mj.policies.entity`) over frozen
executors, acting on a `MultiCameraEnv` of any layout, a layout distribution and events
included.

One set of coordinator weights runs at every capacity: `EntityHierarchical` builds the network
for the env's cameras and targets and loads the saved weights into it (no weight depends on n or
m). Every ``coordinator_period`` steps it assigns targets from the pairs' entity features; the
pairs of an absent camera or target (a smaller layout, a camera that failed) are never assigned,
so the generalist re-plans around a failed camera at its next decision.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import torch

from amot_mj.encoding import entity_bounds
from amot_mj.envs.common import entity_observation, pair_presence
from amot_mj.errors import FileFormatError, MissingFileError
from amot_mj.io import read_json
from amot_mj.policies.hierarchical import (
    SEMANTIC_FIELDS,
    ExecutorBank,
    PeriodicAssigner,
    check_config,
)
from amot_mj.policies.io import PolicyLoadError, load_policy

__all__ = ["SHIPPED_FOLDER", "EntityHierarchical", "find_generalist", "is_generalist"]

SHIPPED_FOLDER = "hrl_generalist"  # assets/policies/<this>/<name>/: the shipped generalists


def find_generalist(cfg) -> Path | None:
    """The shipped generalist whose optics and coordinator period are ``cfg``'s, if any: the
    policy `amot_mj.policies.make_policy` takes for ``"hrl"`` where no specialist was trained for
    the env's layout.

    Args:
        cfg: The env's config (any layout).

    Returns:
        Its folder (``assets/policies/hrl_generalist/<name>/``, the first that fits in the order
        of `amot_mj.policies.shipped.generalist_folders`: a frozen sweep's before a development
        run's), or None where none is shipped or none fits.
    """
    from amot_mj.policies.shipped import generalist_folders

    for folder in generalist_folders(SHIPPED_FOLDER):
        try:
            saved = read_json(folder / "config.json", "hierarchy description", ("config",))
            check_config(saved["config"], cfg, str(folder), SEMANTIC_FIELDS +
                         ("coordinator_period",))
        except (FileFormatError, OSError, PolicyLoadError, AttributeError, TypeError):
            continue
        if is_generalist(folder):
            return folder
    return None


def is_generalist(folder) -> bool:
    """Whether a hierarchy folder's coordinator is the layout-free (entity) one.

    Args:
        folder: A coordinator run folder or a policy folder.

    Returns:
        True where its ``coordinator.json`` (or ``best/policy.json``) describes an entity
        policy; False otherwise, a missing or unreadable description included (the loader that
        follows names the problem).
    """
    for stem in (Path(folder) / "coordinator", Path(folder) / "best" / "policy"):
        f = stem.with_suffix(".json")
        if f.is_file():
            try:
                meta = read_json(f, "policy description")
            except (FileFormatError, OSError):
                return False
            pol = meta.get("policy") if isinstance(meta, dict) else None
            return isinstance(pol, dict) and pol.get("class") == "entity"
    return False


class EntityHierarchical(PeriodicAssigner):
    """The layout-free coordinator + executors on a `MultiCameraEnv` of any layout.

    Args:
        env: The `MultiCameraEnv` it acts on.
        coordinator: A trained `amot_mj.policies.entity.EntityCoordinatorPolicy` (of any
            capacity: its weights are copied into one built for ``env``).
        executors: The frozen executors that track the assignment.
    """

    name = "hrl"

    def __init__(self, env, coordinator, executors: ExecutorBank):
        super().__init__(env)
        from gymnasium import spaces

        from amot_mj.policies.entity import EntityCoordinatorPolicy

        if not isinstance(coordinator, EntityCoordinatorPolicy):
            raise PolicyLoadError(f"EntityHierarchical needs an entity coordinator, got "
                                  f"{type(coordinator).__name__}")
        self.n, self.m = len(env.possible_agents), env.sim.m
        low, high = entity_bounds(env.cfg)
        obs = spaces.Box(np.tile(low, self.n * self.m), np.tile(high, self.n * self.m),
                         dtype=np.float32)
        net = EntityCoordinatorPolicy(obs, spaces.MultiBinary(self.n * self.m), lambda _: 0.0,
                                      n_cameras=self.n, n_targets=self.m,
                                      hidden=coordinator.hidden, blocks=coordinator.blocks,
                                      heads=coordinator.heads, pooling=coordinator.pooling)
        net.load_state_dict(coordinator.state_dict())
        self.coordinator, self.executors = net.eval(), executors
        self.period = env.cfg.coordinator_period
        self.t = 0
        self._assignment = np.zeros((self.n, self.m), dtype=bool)

    @classmethod
    def load(cls, env, path, shipped: bool = False) -> EntityHierarchical:
        """Load a generalist hierarchy from a coordinator run folder or a policy folder.

        Args:
            env: The `MultiCameraEnv` it acts on; its optics must agree with the saved config's
                (its layout need not).
            path: The folder: ``config.json`` (``config``, ``executors``) and the coordinator
                (``coordinator.pt`` or ``best/policy.pt``).
            shipped: The folder is a shipped one (`find_generalist`), not one the user gave.

        Returns:
            The policy, its ``source`` naming the files it loaded.

        Raises:
            MissingFileError: No ``config.json`` or no coordinator model in the folder.
            PolicyLoadError: The description is malformed, the coordinator is not an entity
                one, or the saved optics differ from the env's.
        """
        from amot_mj.policies.source import learned

        folder = Path(path)
        meta_file = folder / "config.json"
        if not meta_file.is_file():
            raise MissingFileError(f"no generalist hierarchy at {folder} (config.json missing); "
                                   "train one with amot-mj train-coordinator --policy entity")
        try:
            meta = read_json(meta_file, "hierarchy description", ("config",),
                             "restore the policy folder or ship it again")
        except FileFormatError as err:
            raise PolicyLoadError(str(err)) from None
        if not isinstance(meta["config"], dict) or not isinstance(meta.get("executors", ""), str):
            raise PolicyLoadError(f"hierarchy description {meta_file}: 'config' must be an object "
                                  "and 'executors' a folder name")
        check_config(meta["config"], env.cfg, f"generalist hierarchy {folder}",
                     SEMANTIC_FIELDS + ("coordinator_period",))
        stem = next((f for f in (folder / "coordinator", folder / "best" / "policy")
                     if f.with_suffix(".pt").is_file()), None)
        if stem is None:
            raise MissingFileError(f"no coordinator model (coordinator.pt or best/policy.pt) in "
                                   f"{folder}")
        ex_dir = Path(meta.get("executors", "executors"))
        if not ex_dir.is_absolute():
            ex_dir = folder / ex_dir
        from amot_mj.seeds import MAX_EXECUTOR_K

        # K is the bank's largest k, as in training (`amot_mj.train.phases`), not the config's
        bank = ExecutorBank.load(ex_dir, env.cfg, k_max=MAX_EXECUTOR_K)
        policy = cls(env, load_policy(stem), bank)
        source = learned(stem.with_suffix(".pt"), None if shipped else path, ex_dir)
        source["generalist"] = True  # one coordinator for any layout, not this layout's own
        source["text"] = "the generalist (layout-free coordinator) " + source["text"].removeprefix(
            "the policy ")
        policy.source = source
        return policy

    def __repr__(self) -> str:
        return (f"EntityHierarchical(generalist coordinator on n{self.n}m{self.m}, "
                f"{self.source.get('file', 'weights in memory')})")

    @torch.no_grad()
    def act_array(self, observations: dict) -> np.ndarray:
        """At the start of each period the coordinator assigns targets from every pair's entity
        features; every step the executors track the assignment.

        Args:
            observations: The live agents' observations (the features are read from the env's
                simulation, which they come from).

        Returns:
            (n,) int actions in 0..8, one per camera in agent order.
        """
        sim = self.env.sim
        rp = np.asarray(self.env.rp)[..., :3]  # the env's encoding (absent pairs: zeros)
        seen = pair_presence(sim)
        if self.t % self.period == 0:
            x = entity_observation(sim, rp)
            logits = self.coordinator.mlp_extractor.forward_actor(
                torch.as_tensor(x.reshape(1, -1)))
            self._assignment = (logits.reshape(self.n, self.m) > 0).numpy()
        self._assignment &= seen  # a camera that failed mid-period is given nothing
        self.t += 1
        return self.executors.act(rp, self._assignment)
