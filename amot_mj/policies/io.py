"""Saving and loading trained networks without executing anything.

A shipped or exported policy is two files: ``<stem>.pt`` (a torch state_dict, read with
``torch.load(weights_only=True)``) and ``<stem>.json`` (what builds the network: algorithm,
spaces, architecture). Training checkpoints (SB3 zips, for ``--resume``) are read with every
pickled entry replaced by objects we build (`safe_sb3_load`), so nothing is unpickled either.
"""

from __future__ import annotations

import json
import zipfile
from pathlib import Path

import numpy as np
import torch
from gymnasium import spaces

from amot_mj.errors import FileFormatError
from amot_mj.io import atomic_torch_save, atomic_write_json, load_weights, read_json

ACTIVATIONS = {"tanh": torch.nn.Tanh, "relu": torch.nn.ReLU}
POLICY_KEYS = ("algo", "observation_space", "action_space", "activation")


class PolicyLoadError(FileFormatError):
    """A saved policy is missing, corrupt, or does not fit the environment."""


def _space_to_json(space) -> dict:
    if isinstance(space, spaces.Box):
        return {"type": "Box", "shape": list(space.shape), "low": space.low.ravel().tolist(),
                "high": space.high.ravel().tolist()}
    if isinstance(space, spaces.Discrete):
        return {"type": "Discrete", "n": int(space.n)}
    if isinstance(space, spaces.MultiBinary):
        return {"type": "MultiBinary", "n": int(np.prod(space.shape))}
    raise TypeError(f"cannot export space {space}")


def space_from_json(d: dict):
    if d["type"] == "Box":
        shape = tuple(d["shape"])
        return spaces.Box(np.array(d["low"], np.float32).reshape(shape),
                          np.array(d["high"], np.float32).reshape(shape), dtype=np.float32)
    if d["type"] == "Discrete":
        return spaces.Discrete(d["n"])
    if d["type"] == "MultiBinary":
        return spaces.MultiBinary(d["n"])
    raise PolicyLoadError(f"unknown space type {d['type']!r}")


def _activation_name(policy) -> str:
    for name, cls in ACTIVATIONS.items():
        if policy.activation_fn is cls:
            return name
    raise TypeError(f"unsupported activation {policy.activation_fn}")


def export_sb3_policy(model, stem: Path, extra: dict | None = None) -> None:
    """Write ``stem.pt`` + ``stem.json`` for an SB3 PPO or DQN model (atomically)."""
    from stable_baselines3 import DQN

    stem = Path(stem)
    stem.parent.mkdir(parents=True, exist_ok=True)
    from amot_mj.policies.structured import PairwiseCoordinatorPolicy

    algo = "dqn" if isinstance(model, DQN) else "ppo"
    pol = model.policy
    meta = {"format": "amot_mj.policy/1", "algo": algo,
            "observation_space": _space_to_json(model.observation_space),
            "action_space": _space_to_json(model.action_space),
            "net_arch": pol.net_arch, "activation": _activation_name(pol), **(extra or {})}
    if isinstance(pol, PairwiseCoordinatorPolicy):
        meta["policy"] = {"class": "pairwise", "n_cameras": pol.n_cameras,
                          "n_targets": pol.n_targets, "hidden": pol.hidden,
                          "row_context": pol.row_context, "range_mask": pol.range_mask}
    atomic_torch_save(pol.state_dict(), stem.with_suffix(".pt"))
    atomic_write_json(stem.with_suffix(".json"), meta)


def build_sb3_policy(meta: dict):
    from stable_baselines3.common.policies import ActorCriticPolicy
    from stable_baselines3.dqn.policies import DQNPolicy

    from amot_mj.policies.structured import PairwiseCoordinatorPolicy

    obs, act = space_from_json(meta["observation_space"]), space_from_json(meta["action_space"])
    if meta.get("policy", {}).get("class") == "pairwise":
        p = meta["policy"]
        return PairwiseCoordinatorPolicy(obs, act, lambda _: 0.0, n_cameras=p["n_cameras"],
                                         n_targets=p["n_targets"], hidden=p["hidden"],
                                         row_context=p.get("row_context", False),
                                         range_mask=p.get("range_mask"),
                                         activation_fn=ACTIVATIONS[meta["activation"]])
    cls = {"ppo": ActorCriticPolicy, "dqn": DQNPolicy}.get(meta.get("algo"))
    if cls is None:
        raise PolicyLoadError(f"unknown algo {meta.get('algo')!r}")
    return cls(obs, act, lambda _: 0.0, net_arch=meta["net_arch"],
               activation_fn=ACTIVATIONS[meta["activation"]])


def load_policy(stem: Path):
    """Load ``stem.pt`` + ``stem.json`` into an SB3 policy (eval mode, CPU)."""
    stem = Path(stem)
    pt, js = stem.with_suffix(".pt"), stem.with_suffix(".json")
    for f in (pt, js):
        if not f.is_file():
            raise FileNotFoundError(f"policy file {f} is missing")
    fix = "re-export the policy (scripts/ship_policies.py) or retrain it"
    try:
        meta = read_json(js, "policy description", POLICY_KEYS, fix)
        policy = build_sb3_policy(meta)
    except FileFormatError as err:
        raise PolicyLoadError(str(err)) from None
    except (KeyError, TypeError, ValueError, IndexError) as err:
        raise PolicyLoadError(f"policy description {js} is malformed ({type(err).__name__}: "
                              f"{err}); {fix}") from None
    try:
        state = load_weights(pt, "policy weights")
    except FileFormatError as err:
        raise PolicyLoadError(str(err)) from None
    try:
        policy.load_state_dict(state)
    except Exception as err:
        raise PolicyLoadError(f"cannot load weights {pt}: {str(err).splitlines()[0][:300]}. The "
                              "file is corrupt or was saved for other network shapes; retrain or "
                              "restore it") from None
    policy.set_training_mode(False)
    policy.meta = meta
    return policy


def _sb3_data_keys(path: Path) -> dict:
    try:
        with zipfile.ZipFile(path) as z:
            data = json.loads(z.read("data"))
            for member in ("policy.pth",):
                z.read(member)  # checks the CRC: a truncated or damaged member fails here
        if not isinstance(data, dict):
            raise json.JSONDecodeError("not an object", "", 0)
        return data
    except (zipfile.BadZipFile, KeyError, json.JSONDecodeError, EOFError, OSError,
            UnicodeDecodeError) as err:
        raise PolicyLoadError(f"checkpoint {path} is corrupt or truncated ({err}); delete it to "
                              "restart, or restore the previous copy") from None


def safe_sb3_load(cls, path: Path, env, schedules: dict, objects: dict | None = None):
    """Load an SB3 checkpoint replacing every pickled entry with our own objects.

    ``schedules``: name -> float for the schedule entries (lr_schedule, clip_range, ...);
    ``objects``: other entries we rebuild (policy_kwargs). Raises PolicyLoadError when the zip
    holds a pickled entry we do not know how to rebuild.
    """
    from stable_baselines3.common.buffers import DictRolloutBuffer, ReplayBuffer, RolloutBuffer
    from stable_baselines3.common.utils import ConstantSchedule

    data = _sb3_data_keys(Path(path))
    replace = {
        "policy_class": cls.policy_aliases["MlpPolicy"],
        "observation_space": env.observation_space,
        "action_space": env.action_space,
        "_last_obs": None, "_last_original_obs": None, "_last_episode_starts": None,
        "ep_info_buffer": None, "ep_success_buffer": None,
        "rollout_buffer_class": RolloutBuffer, "replay_buffer_class": ReplayBuffer,
        "rollout_buffer_kwargs": {}, "replay_buffer_kwargs": {}, **(objects or {}),
    }
    del DictRolloutBuffer
    custom = {}
    for key, value in data.items():
        if isinstance(value, dict) and ":serialized:" in value:
            if key in replace:
                custom[key] = replace[key]
            elif key in schedules:
                custom[key] = ConstantSchedule(float(schedules[key]))
            else:
                raise PolicyLoadError(f"checkpoint {path} holds a pickled entry {key!r} that "
                                      "amot_mj will not unpickle")
    try:
        return cls.load(str(path), env=env, device="cpu", custom_objects=custom)
    except Exception as err:  # SB3 and torch raise many types for a damaged or foreign zip
        raise PolicyLoadError(f"checkpoint {path} cannot be loaded ({type(err).__name__}: "
                              f"{str(err).splitlines()[0][:300] if str(err) else ''}); it is "
                              "damaged or was saved for other shapes - delete it to restart, or "
                              "restore the previous copy") from None
