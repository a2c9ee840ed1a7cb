"""Saving and loading trained networks without executing anything.

A shipped or exported policy is two files: ``<stem>.pt`` (a torch state_dict, read with
``torch.load(weights_only=True)``) and ``<stem>.json`` (what builds the network: algorithm,
spaces, architecture). Training checkpoints (SB3 zips, for ``--resume``) are read with every
pickled entry replaced by objects we build
(`amot_mj.policies.sb3_checkpoints.safe_sb3_load`), so nothing is unpickled either.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from amot_mj.errors import FileFormatError, MissingFileError
from amot_mj.io import (
    atomic_torch_save,
    atomic_write_json,
    first_line,
    load_weights,
    read_json,
)

ACTIVATION_NAMES = ("relu", "tanh")


def activations() -> dict:
    """The activations a policy description may name.

    Returns:
        {name: torch activation class}: ``"tanh"`` and ``"relu"``.
    """
    import torch

    return {"tanh": torch.nn.Tanh, "relu": torch.nn.ReLU}
POLICY_KEYS = ("algo", "observation_space", "action_space", "activation")


class PolicyLoadError(FileFormatError):
    """A saved policy is missing, corrupt, or does not fit the environment."""


def _space_to_json(space) -> dict:
    from gymnasium import spaces

    if isinstance(space, spaces.Box):
        return {"type": "Box", "shape": list(space.shape), "low": space.low.ravel().tolist(),
                "high": space.high.ravel().tolist()}
    if isinstance(space, spaces.Discrete):
        return {"type": "Discrete", "n": int(space.n)}
    if isinstance(space, spaces.MultiBinary):
        return {"type": "MultiBinary", "n": int(np.prod(space.shape))}
    raise TypeError(f"cannot export space {space}")


def space_from_json(d: dict):
    """The Gymnasium space a policy's metadata describes.

    Args:
        d: The space's JSON dict: ``type`` (``"Box"``, ``"Discrete"`` or ``"MultiBinary"``),
            and ``shape``, ``low``, ``high`` (a Box) or ``n``.

    Returns:
        The space (a Box is float32).

    Raises:
        PolicyLoadError: Another type.
    """
    from gymnasium import spaces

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
    for name, cls in activations().items():
        if policy.activation_fn is cls:
            return name
    raise TypeError(f"unsupported activation {policy.activation_fn}")


def export_sb3_policy(model, stem: Path, extra: dict | None = None) -> None:
    """Write ``stem.pt`` + ``stem.json`` for an SB3 PPO or DQN model (atomically).

    Args:
        model: The SB3 PPO or DQN model; its policy's state_dict goes to ``stem.pt``, its
            algorithm, spaces, architecture and activation to ``stem.json``.
        stem: The files' path without suffix; its folder is made.
        extra: More entries for ``stem.json`` (e.g. ``config``, ``num_timesteps``); they may
            override the written ones.
    """
    from stable_baselines3 import DQN

    stem = Path(stem)
    stem.parent.mkdir(parents=True, exist_ok=True)
    from amot_mj.policies.entity import EntityCoordinatorPolicy
    from amot_mj.policies.structured import PairwiseCoordinatorPolicy

    algo = "dqn" if isinstance(model, DQN) else "ppo"
    pol = model.policy
    meta = {"format": "amot_mj.policy/1", "algo": algo,
            "observation_space": _space_to_json(model.observation_space),
            "action_space": _space_to_json(model.action_space),
            "net_arch": pol.net_arch, "activation": _activation_name(pol), **(extra or {})}
    if isinstance(pol, EntityCoordinatorPolicy):
        meta["policy"] = {"class": "entity", "n_cameras": pol.n_cameras,
                          "n_targets": pol.n_targets, "hidden": pol.hidden,
                          "blocks": pol.blocks, "heads": pol.heads, "pooling": pol.pooling}
    if isinstance(pol, PairwiseCoordinatorPolicy):
        meta["policy"] = {"class": "pairwise", "n_cameras": pol.n_cameras,
                          "n_targets": pol.n_targets, "hidden": pol.hidden,
                          "row_context": pol.row_context, "range_mask": pol.range_mask}
    atomic_torch_save(pol.state_dict(), stem.with_suffix(".pt"))
    atomic_write_json(stem.with_suffix(".json"), meta)


MAX_WIDTH = 4096  # hidden units of one layer (shipped: 64-128)
MAX_DEPTH = 16  # hidden layers of one network (shipped: 2)
MAX_PARAMS = 2 ** 24  # weights of one network, counted from the description before building it
MAX_SPACE = 2 ** 16  # observation features, discrete actions or assignment bits


def _space_size(d, what: str) -> int:
    if not isinstance(d, dict) or d.get("type") not in ("Box", "Discrete", "MultiBinary"):
        raise PolicyLoadError(f"{what} must be a Box, Discrete or MultiBinary description")
    if d["type"] == "Box":
        shape = d.get("shape")
        if not isinstance(shape, list) or not 1 <= len(shape) <= 4 or not all(
                isinstance(x, int) and not isinstance(x, bool) and x >= 1 for x in shape):
            raise PolicyLoadError(f"{what} shape {shape!r:.80} must be 1 to 4 positive integers")
        size = int(np.prod(shape, dtype=np.float64))
    else:
        size = d.get("n")
        if isinstance(size, bool) or not isinstance(size, int) or size < 1:
            raise PolicyLoadError(f"{what} n={size!r:.80} must be a positive integer")
    if size > MAX_SPACE:
        raise PolicyLoadError(f"{what} has {size} elements, more than the {MAX_SPACE} allowed")
    return size


def _widths(arch, what: str) -> list[list[int]]:
    """The hidden sizes of each network in ``arch`` (a list, or SB3's dict of pi/vf/qf lists)."""
    nets = list(arch.values()) if isinstance(arch, dict) else [arch]
    if isinstance(arch, dict) and not set(arch) <= {"pi", "vf", "qf"}:
        raise PolicyLoadError(f"{what} keys {sorted(arch)} are not pi, vf or qf")
    for net in nets:
        if not isinstance(net, list) or len(net) > MAX_DEPTH or not all(
                isinstance(w, int) and not isinstance(w, bool) and 1 <= w <= MAX_WIDTH
                for w in net):
            raise PolicyLoadError(f"{what} {arch!r:.120} must list at most {MAX_DEPTH} layer "
                                  f"widths, each 1..{MAX_WIDTH}")
    return nets


def check_network(meta: dict, where: str) -> None:
    """The network a policy description builds is within `MAX_WIDTH`, `MAX_DEPTH` and
    `MAX_PARAMS`, checked from the JSON alone (torch builds nothing before this passes), and its
    algorithm and class are ones amot_mj writes.

    Args:
        meta: The policy description (``<stem>.json``, parsed).
        where: Names the description in the error messages.

    Raises:
        PolicyLoadError: An unknown algorithm, activation, space or policy class, or a network
            beyond the limits.
    """
    algo = meta.get("algo")
    if algo not in ("ppo", "dqn"):
        raise PolicyLoadError(f"{where}: unknown algo {algo!r:.80}; amot_mj writes ppo or dqn")
    if meta.get("activation") not in ACTIVATION_NAMES:
        raise PolicyLoadError(f"{where}: activation {meta.get('activation')!r:.80} is not one "
                              f"of {sorted(ACTIVATION_NAMES)}")
    n_in = _space_size(meta["observation_space"], f"{where}: observation_space")
    n_out = _space_size(meta["action_space"], f"{where}: action_space")
    pol = meta.get("policy")
    if pol is not None:
        kind = pol.get("class") if isinstance(pol, dict) else None
        if kind not in ("pairwise", "entity"):
            raise PolicyLoadError(f"{where}: policy {pol!r:.80} is not a pairwise or entity "
                                  "description")
        if algo != "ppo":
            raise PolicyLoadError(f"{where}: the {kind} policy is a PPO policy, not {algo!r}")
        limits = [("n_cameras", 16), ("n_targets", 16), ("hidden", MAX_WIDTH)]
        if kind == "entity":
            limits += [("blocks", MAX_DEPTH), ("heads", 64)]
        for key, hi in limits:
            v = pol.get(key)
            if isinstance(v, bool) or not isinstance(v, int) or not 1 <= v <= hi:
                raise PolicyLoadError(f"{where}: policy.{key}={v!r:.80} must be an integer in "
                                      f"1..{hi}")
        if kind == "entity" and pol["hidden"] % pol["heads"]:
            raise PolicyLoadError(f"{where}: policy.hidden={pol['hidden']} is not a multiple "
                                  f"of policy.heads={pol['heads']}")
        if kind == "entity" and pol.get("pooling", "meanmax") not in ("meanmax", "mean"):
            raise PolicyLoadError(f"{where}: policy.pooling={pol.get('pooling')!r:.80} is not "
                                  "meanmax or mean")
        return
    params = 0
    for net in _widths(meta.get("net_arch", [64, 64]), f"{where}: net_arch"):
        sizes = [n_in, *net, n_out]
        params += sum(a * b + b for a, b in zip(sizes[:-1], sizes[1:], strict=True))
    if params > MAX_PARAMS:
        raise PolicyLoadError(f"{where}: net_arch {meta.get('net_arch')} has {params} weights, "
                              f"more than the {MAX_PARAMS} allowed")


def build_sb3_policy(meta: dict):
    """A fresh SB3 policy built from a saved policy's metadata, ready for its weights.

    Args:
        meta: The policy description (spaces, algorithm, architecture, activation), as
            `export_sb3_policy` writes it; check it with `check_network` first.

    Returns:
        The untrained policy: a PPO ``ActorCriticPolicy``, a ``DQNPolicy``, the
        `PairwiseCoordinatorPolicy` or the `EntityCoordinatorPolicy`.

    Raises:
        PolicyLoadError: An unknown algorithm or space type.
    """
    from stable_baselines3.common.policies import ActorCriticPolicy
    from stable_baselines3.dqn.policies import DQNPolicy

    from amot_mj.policies.structured import PairwiseCoordinatorPolicy

    obs, act = space_from_json(meta["observation_space"]), space_from_json(meta["action_space"])
    if meta.get("policy", {}).get("class") == "entity":
        from amot_mj.policies.entity import EntityCoordinatorPolicy

        p = meta["policy"]
        return EntityCoordinatorPolicy(obs, act, lambda _: 0.0, n_cameras=p["n_cameras"],
                                       n_targets=p["n_targets"], hidden=p["hidden"],
                                       blocks=p["blocks"], heads=p["heads"],
                                       pooling=p.get("pooling", "meanmax"),
                                       activation_fn=activations()[meta["activation"]])
    if meta.get("policy", {}).get("class") == "pairwise":
        p = meta["policy"]
        return PairwiseCoordinatorPolicy(obs, act, lambda _: 0.0, n_cameras=p["n_cameras"],
                                         n_targets=p["n_targets"], hidden=p["hidden"],
                                         row_context=p.get("row_context", False),
                                         range_mask=p.get("range_mask"),
                                         activation_fn=activations()[meta["activation"]])
    cls = {"ppo": ActorCriticPolicy, "dqn": DQNPolicy}.get(meta.get("algo"))
    if cls is None:
        raise PolicyLoadError(f"unknown algo {meta.get('algo')!r}")
    return cls(obs, act, lambda _: 0.0, net_arch=meta["net_arch"],
               activation_fn=activations()[meta["activation"]])


def load_policy(stem: Path):
    """Load ``stem.pt`` + ``stem.json`` into an SB3 policy (eval mode, CPU).

    Args:
        stem: The files' path without suffix.

    Returns:
        The SB3 policy with its weights, its description as ``meta``.

    Raises:
        MissingFileError: Either file is missing.
        PolicyLoadError: The description or the weights are malformed, beyond the limits, or do
            not fit each other.
    """
    stem = Path(stem)
    pt, js = stem.with_suffix(".pt"), stem.with_suffix(".json")
    for f in (pt, js):
        if not f.is_file():
            raise MissingFileError(f"policy file {f} is missing")
    fix = "re-export the policy (scripts/ship_policies.py) or retrain it"
    try:
        meta = read_json(js, "policy description", POLICY_KEYS, fix)
        check_network(meta, f"policy description {js}")
        check_state_file(pt, "policy weights", fix)  # before torch is imported
        policy = build_sb3_policy(meta)
    except FileFormatError as err:
        raise PolicyLoadError(str(err)) from None
    except (KeyError, TypeError, ValueError, IndexError) as err:
        raise PolicyLoadError(f"policy description {js} is malformed ({type(err).__name__}: "
                              f"{err}); {fix}") from None
    import torch

    try:
        state = load_weights(pt, "policy weights")
    except FileFormatError as err:
        raise PolicyLoadError(str(err)) from None
    odd = [k for k, v in state.items() if not isinstance(v, torch.Tensor)
           or (v.is_floating_point() and v.dtype != torch.float32)]
    if odd:
        v = state[odd[0]]
        raise PolicyLoadError(f"policy weights {pt}: entry {odd[0]!r} is "
                              f"{getattr(v, 'dtype', type(v).__name__)}, not a float32 tensor; "
                              f"{fix}")
    try:
        policy.load_state_dict(state)
    except Exception as err:
        raise PolicyLoadError(f"cannot load weights {pt}: {first_line(err)[:300]}. The "
                              "file is corrupt or was saved for other network shapes; retrain or "
                              "restore it") from None
    policy.set_training_mode(False)
    policy.meta = meta
    return policy


_TORCH_DTYPES = {"FloatStorage": "torch.float32", "DoubleStorage": "torch.float64",
                 "HalfStorage": "torch.float16", "BFloat16Storage": "torch.bfloat16"}


def check_state_file(pt: Path, what: str, fix: str) -> None:
    """Check a weights file without torch (`amot_mj.weights`): every entry a tensor, a floating
    one float32 and finite.

    Args:
        pt: The ``.pt`` weights file.
        what: Names the file in the error messages (e.g. ``"policy weights"``).
        fix: What to do about a bad file, appended to the messages.

    Raises:
        PolicyLoadError: An entry that is no tensor, another float dtype, or holds NaN or
            infinite values; it names the entry.
    """
    from amot_mj.weights import read_state_arrays

    for key, v in read_state_arrays(pt, what, fix).items():
        kind = getattr(v, "torch_type", None)
        if kind is None or (kind in _TORCH_DTYPES and kind != "FloatStorage"):
            got = _TORCH_DTYPES.get(kind) or type(v).__name__
            raise PolicyLoadError(f"{what} {pt}: entry {key!r:.80} is {got}, not a float32 "
                                  f"tensor; {fix}")
        if kind == "FloatStorage" and not np.isfinite(v).all():
            raise PolicyLoadError(f"{what} {pt}: tensor {key!r:.80} holds NaN or infinite "
                                  f"values; {fix}")
