"""The hierarchy: a coordinator (target assignment) over frozen executors (one model per k)."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import torch
from gymnasium import spaces

from amot_mj.config import Config, from_dict
from amot_mj.control import select_assigned
from amot_mj.encoding import rp_bounds
from amot_mj.errors import FileFormatError, MissingFileError
from amot_mj.io import read_json
from amot_mj.policies.base import Policy, stack_observations
from amot_mj.policies.io import PolicyLoadError, load_policy

# Config fields that change what an observation or action means; a loaded model must agree.
SEMANTIC_FIELDS = ("fovx_deg", "fovy_deg", "max_range", "range_metric", "step_deg", "arena_size",
                   "camera_height", "pan_range_deg", "tilt_range_deg")


def check_spaces(model, obs_space, act_space, what: str) -> None:
    """Check that a loaded model fits the environment's spaces.

    Args:
        model: The model (an SB3 model or policy), read for its ``observation_space`` and
            ``action_space``.
        obs_space: The environment's observation space; only its shape must match.
        act_space: The environment's action space; its type and ``n`` must match.
        what: Names the model in the error message (e.g. ``"coordinator"``).

    Raises:
        PolicyLoadError: The observation shape or the action space differs.
    """
    got_o, got_a = model.observation_space, model.action_space
    problems = []
    if getattr(got_o, "shape", None) != obs_space.shape:
        problems.append(f"observation shape {got_o.shape} != environment's {obs_space.shape}")
    if type(got_a) is not type(act_space) or getattr(got_a, "n", None) != getattr(act_space, "n", None):
        problems.append(f"action space {got_a} != environment's {act_space}")
    if problems:
        raise PolicyLoadError(f"{what} does not fit this environment: " + "; ".join(problems))


def check_config(saved: dict, cfg: Config, what: str, fields=SEMANTIC_FIELDS) -> None:
    """Check that a trained model's saved config agrees with the environment's.

    Args:
        saved: The config the model was trained with, as a dict of fields; a field it lacks is
            not compared.
        cfg: The environment's config.
        what: Names the model in the error message.
        fields: The fields compared: those that change what the model sees or does (default
            `SEMANTIC_FIELDS`).

    Raises:
        PolicyLoadError: Any of ``fields`` differs, with the (saved, environment) values.
    """
    diff = {f: (saved.get(f), cfg.to_dict().get(f)) for f in fields
            if f in saved and saved.get(f) != cfg.to_dict().get(f)}
    if diff:
        raise PolicyLoadError(f"{what} was trained with other settings (saved, environment): {diff}")


@torch.no_grad()
def greedy_actions(policy, obs: np.ndarray) -> np.ndarray:
    """The deterministic (argmax) discrete action of an SB3 PPO or DQN policy for a batch: one
    forward pass, without SB3's per-call checks. Equals ``policy.predict(obs, True)[0]``.

    Args:
        policy: The SB3 policy (``model.policy``): a DQN policy (``q_net``) or a PPO
            actor-critic policy.
        obs: (B, n_in) float observations.

    Returns:
        (B,) int64 argmax actions.
    """
    x = torch.as_tensor(obs, dtype=torch.float32)
    if hasattr(policy, "q_net"):
        return policy.q_net(x).argmax(dim=-1).numpy()
    latent = policy.mlp_extractor.forward_actor(policy.extract_features(x, policy.pi_features_extractor))
    return policy.action_net(latent).argmax(dim=-1).numpy()


class FrozenMLP:
    """The argmax action of a frozen SB3 MLP policy (PPO actor or DQN Q-net) in numpy.

    For the tiny executor networks, torch's per-call overhead (about 0.15 ms) is most of the
    time of a forward pass; a numpy copy of the same float32 weights computes the same logits in
    a few microseconds. ``act`` equals `greedy_actions` except where two logits are within
    float32 rounding of each other (tests check agreement on random and real observations).

    Args:
        policy: The SB3 policy (``model.policy``): a DQN policy, or a PPO policy with a Flatten
            features extractor. Its float32 Linear, Tanh and ReLU layers are read as numpy views,
            so later weight updates are seen; any other layer is a TypeError.
    """

    def __init__(self, policy):
        if hasattr(policy, "q_net"):
            modules = list(policy.q_net.q_net)
        else:
            from stable_baselines3.common.torch_layers import FlattenExtractor

            if not isinstance(policy.pi_features_extractor, FlattenExtractor):
                raise TypeError("FrozenMLP needs a Flatten features extractor")
            modules = list(policy.mlp_extractor.policy_net) + [policy.action_net]
        # (W^T (in, out), b (out,), activation or None): views of the torch parameters, not
        # copies, so the numpy path always computes with the policy's current weights
        self.layers = []
        for mod in modules:
            if isinstance(mod, torch.nn.Linear):
                w, b = mod.weight.detach().numpy(), mod.bias.detach().numpy()
                if w.dtype != np.float32:
                    raise TypeError(f"FrozenMLP needs float32 weights, got {w.dtype}")
                self.layers.append([w.T, b, None])
            elif isinstance(mod, (torch.nn.Tanh, torch.nn.ReLU)):
                self.layers[-1][2] = np.tanh if isinstance(mod, torch.nn.Tanh) else _relu
            else:
                raise TypeError(f"FrozenMLP cannot run layer {type(mod).__name__}")

    def logits(self, obs: np.ndarray) -> np.ndarray:
        """The network's outputs for a batch.

        Args:
            obs: (B, n_in) observations (cast to float32).

        Returns:
            (B, n_out) float32 logits (PPO) or Q-values (DQN).
        """
        x = np.asarray(obs, dtype=np.float32)
        for w, b, act in self.layers:
            x = x @ w + b
            if act is not None:
                x = act(x)
        return x

    def act(self, obs: np.ndarray) -> np.ndarray:
        """The argmax actions of a batch.

        Args:
            obs: (B, n_in) observations (cast to float32).

        Returns:
            (B,) int argmax actions of `logits`.
        """
        return self.logits(obs).argmax(axis=-1)


def _relu(x: np.ndarray) -> np.ndarray:
    return np.maximum(x, 0.0)


class ExecutorBank:
    """Frozen executor models for k = 1..K; implements `ExecutorPolicy`.

    Inference is batched: per call, one forward pass per model size over every camera that has
    that many assigned targets (at most K forward passes), never one per camera.

    Args:
        models: {k: SB3 model for k assigned targets}; every k from 1 to the largest must be
            there, each with a (3k,) observation and 9 actions.
        cfg: The config the executors run with (their encoding's bounds and the default K).
        k_max: K, the most assigned targets a camera tracks (those beyond it, farthest from its
            optical axis, are dropped); None: ``cfg.max_executor_targets``. Capped at the
            largest k of ``models``.

    Raises:
        PolicyLoadError: A model does not fit its k, or some k below the largest is missing.
    """

    def __init__(self, models: dict[int, object], cfg: Config, k_max: int | None = None):
        self.cfg = cfg
        self.models = dict(sorted(models.items()))
        top = max(self.models)
        low, high = rp_bounds(cfg)
        for k, model in self.models.items():
            box = spaces.Box(np.tile(low, k), np.tile(high, k), dtype=np.float32)
            check_spaces(model, box, spaces.Discrete(9), f"executor model for k={k}")
        missing = sorted(set(range(1, top + 1)) - set(self.models))
        if missing:
            raise PolicyLoadError(f"executor models missing for k={missing}")
        # K: assigned targets beyond it are dropped (the ones farthest from the optical axis)
        self.k_max = min(top, cfg.max_executor_targets if k_max is None else k_max)
        self.fast = {k: FrozenMLP(model) for k, model in self.models.items()}

    @classmethod
    def load(cls, folder: Path, cfg: Config, k_max: int | None = None) -> ExecutorBank:
        """Load the executors of a folder.

        Args:
            folder: A folder with ``k1.pt/.json, k2...`` (shipped) or ``k1/best/policy.pt`` (a
                run).
            cfg: The config the executors run with; each model's saved config must agree with
                it in `SEMANTIC_FIELDS`.
            k_max: K, as in the class; None: ``cfg.max_executor_targets``.

        Returns:
            The bank of the folder's models.

        Raises:
            MissingFileError: The folder holds no executor model.
            PolicyLoadError: A model's config or spaces do not fit ``cfg``.
        """
        from amot_mj.runtime.run_folders import executor_stems

        folder = Path(folder)
        models = {}
        for k, stem in executor_stems(folder).items():
            models[k] = load_policy(stem)
            saved = models[k].meta.get("config", {})
            if not isinstance(saved, dict):
                raise PolicyLoadError(f"{stem}.json: 'config' must be a JSON object")
            check_config(saved, cfg, f"executor {stem}")
        if not models:
            raise MissingFileError(f"no executor models (k1.pt ... or k1/best/policy.pt) in {folder}")
        return cls(models, cfg, k_max)

    def reset(self, seed: int | None = None) -> None:
        """Nothing to clear: the frozen executors have no state.

        Args:
            seed: The episode's seed (unused).
        """
        pass

    def act(self, rp: np.ndarray, assignment: np.ndarray) -> np.ndarray:
        """Each camera's executor model for its number k of assigned targets (at most ``k_max``,
        those nearest its optical axis, in index order) acts on their encoded positions; a camera
        with none holds still (4).

        Args:
            rp: (n, m, 3) float32 encoded relative positions of every target to every camera.
            assignment: (n, m) bool: camera i should cover target j.

        Returns:
            (n,) int64 actions in 0..8.
        """
        rp = np.asarray(rp, dtype=np.float32)
        mask = select_assigned(rp, assignment, self.k_max)
        counts = mask.sum(axis=-1)
        actions = np.full(len(rp), 4, dtype=np.int64)
        for k, model in self.fast.items():
            cams = np.flatnonzero(counts == k)
            if len(cams) == 0:
                continue
            # assigned targets of each camera in index order: (len(cams), k, 3) -> (len(cams), 3k)
            idx = np.sort(np.argsort(~mask[cams], axis=-1, kind="stable")[:, :k], axis=-1)
            obs = np.take_along_axis(rp[cams], idx[..., None], axis=1).reshape(len(cams), -1)
            actions[cams] = model.act(obs)
        return actions

    def act_one(self, rp_cam: np.ndarray, targets: np.ndarray) -> int:
        """One camera, explicit target indices, through SB3's own ``predict`` (reference for the
        batched path; ``k_max`` is not applied).

        Args:
            rp_cam: (m, 3) encoded relative positions of every target to the camera.
            targets: Indices of its assigned targets (taken in sorted order).

        Returns:
            The action in 0..8; 4 (hold) for no targets.
        """
        k = len(targets)
        if k == 0:
            return 4
        obs = rp_cam[np.sort(targets)].reshape(1, -1).astype(np.float32)
        a, _ = self.models[k].predict(obs, deterministic=True)  # SB3's own path, as reference
        return int(a[0])


class PeriodicAssigner(Policy):
    """A hierarchy's bookkeeping: the assignment it re-plans every coordinator period
    (``self._assignment``, (n, m) bool) and the step count that times it (``self.t``)."""

    def reset(self, seed: int | None = None) -> None:
        """Restart the coordinator's period count, so the first step assigns afresh.

        Args:
            seed: The episode's seed (unused: the models act deterministically).
        """
        self.t = 0

    def assignment(self) -> np.ndarray:
        """The assignment of the current coordinator period.

        Returns:
            (n, m) bool: camera i should cover target j (all False before the first step).
        """
        return self._assignment


class Hierarchical(PeriodicAssigner):
    """Coordinator + executors on `MultiCameraEnv`: every ``coordinator_period`` steps the
    coordinator assigns targets from the global state S; each step the executors act.

    Args:
        env: The `MultiCameraEnv` it acts on.
        coordinator: The coordinator model (SB3, with ``predict``): the (n * 3m,) global state
            in, an n * m MultiBinary assignment out.
        executors: The frozen executors that track the assignment.

    Raises:
        PolicyLoadError: The coordinator's spaces do not fit ``env``.
    """

    name = "hrl"

    def __init__(self, env, coordinator, executors: ExecutorBank):
        super().__init__(env)
        cfg = env.cfg
        n, m = len(env.possible_agents), cfg.n_targets
        state = spaces.Box(-np.inf, np.inf, (3 * n * m,), dtype=np.float32)  # S without the
        check_spaces(coordinator, state, spaces.MultiBinary(n * m), "coordinator")  # presence bit
        self.coordinator, self.executors = coordinator, executors
        self.period, self.n, self.m = cfg.coordinator_period, n, m
        self.t = 0
        self._assignment = np.zeros((n, m), dtype=bool)

    @classmethod
    def load(cls, env, path=None) -> Hierarchical:
        """Load a hierarchy: its ``config.json``, coordinator and executors folder.

        Args:
            env: The `MultiCameraEnv` it acts on; the saved config must agree with its own.
            path: A coordinator run folder (runs/<name>/) or a shipped policy folder; None: the
                shipped hierarchy trained for the env's settings (`amot_mj.policies.shipped`).

        Returns:
            The policy, its ``source`` naming the files it loaded.

        Raises:
            MissingFileError: No ``config.json`` or no coordinator model in the folder.
            PolicyLoadError: The description is malformed, or its config or models do not fit
                ``env``.
        """
        from amot_mj.policies.shipped import find_shipped
        from amot_mj.policies.source import learned

        cfg = env.cfg
        folder = Path(path) if path is not None else find_shipped("hrl", cfg)
        meta_file = folder / "config.json"
        if not meta_file.is_file():
            hint = "train one with scripts/train_coordinator.py" if path is None else ""
            raise MissingFileError(f"no hierarchical policy at {folder} (config.json missing) {hint}")
        try:
            meta = read_json(meta_file, "hierarchy description", ("config",),
                             "restore the policy folder or ship it again")
        except FileFormatError as err:
            raise PolicyLoadError(str(err)) from None
        saved_cfg = meta["config"]
        if not isinstance(saved_cfg, dict) or not isinstance(meta.get("executors", ""), str):
            raise PolicyLoadError(f"hierarchy description {meta_file}: 'config' must be an object "
                                  "and 'executors' a folder name")
        # K (max_executor_targets) is the hierarchy's own: its executors run with the saved config
        check_config(saved_cfg, cfg, f"hierarchy {folder}",
                     SEMANTIC_FIELDS + ("n_cameras", "n_targets", "coordinator_period", "mounts"))
        stem = next((f for f in (folder / "coordinator", folder / "best" / "policy")
                     if f.with_suffix(".pt").is_file()), None)
        if stem is None:
            raise MissingFileError(f"no coordinator model (coordinator.pt or best/policy.pt) in {folder}")
        ex_dir = Path(meta.get("executors", "executors"))
        if not ex_dir.is_absolute():
            ex_dir = folder / ex_dir  # relative to the policy folder
        try:
            ex_cfg = from_dict(saved_cfg) if saved_cfg else cfg
        except ValueError as err:
            raise PolicyLoadError(f"hierarchy description {meta_file} holds an invalid config "
                                  f"({err})") from None
        executors = ExecutorBank.load(ex_dir, ex_cfg)
        policy = cls(env, load_policy(stem), executors)
        policy.source = learned(stem.with_suffix(".pt"), path, ex_dir)
        return policy

    def __repr__(self) -> str:
        source = getattr(self, "source", None) or {}
        return (f"Hierarchical(specialist coordinator for n{self.n}m{self.m}, "
                f"{source.get('file', 'weights in memory')})")

    def act_array(self, observations: dict) -> np.ndarray:
        """At the start of each period the coordinator assigns targets from the global state;
        every step the executors track the assignment.

        Args:
            observations: {agent: (3m,) float32 observation}; every agent's is needed (their
                stack is the global state).

        Returns:
            (n,) int actions in 0..8, one per camera in agent order.
        """
        rp = stack_observations(self.agents, observations, self.m).reshape(self.n, self.m, 3)
        if self.t % self.period == 0:
            g, _ = self.coordinator.predict(rp.reshape(-1), deterministic=True)
            self._assignment = np.asarray(g).reshape(self.n, self.m).astype(bool)
        self.t += 1
        return self.executors.act(rp, self._assignment)
