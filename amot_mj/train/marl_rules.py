"""The rules of `amot_mj.train.settings.MARLSettings` that take more than a line: MADDPG's own
knobs, and the MAPPO generalist's (``--policy entity``, which every layout distribution takes)."""

from __future__ import annotations

import math

from amot_mj.errors import UsageError
from amot_mj.policies.limits import NETWORK_SIZES  # the networks' sizes: one source with the loader

__all__ = ["MADDPG_KNOBS", "MAPPO_KNOBS", "check_entity", "check_maddpg_knobs",
           "check_mappo_knobs"]

# MADDPG's own knobs: (lowest excluded, highest included, what MAPPO has instead)
MADDPG_KNOBS = {"tau": (0.0, 1.0, "MAPPO has no target network"),
                "temperature": (0.0, 100.0, "MAPPO samples its actions from a softmax"),
                "train_every": (0, 100_000, "MAPPO updates once per rollout")}
# MAPPO's PPO knobs (the largest allowed)
MAPPO_KNOBS = {"rollout": 100_000, "epochs": 1000, "minibatches": 100_000}


def check_mappo_knobs(s) -> None:
    """``--policy``, ``--blocks``, ``--heads`` and ``--critic-blocks`` (MAPPO's networks) and
    ``--rollout``, ``--epochs`` and ``--minibatches`` (its PPO): MAPPO settings, each in range.

    Args:
        s: The `amot_mj.train.settings.MARLSettings`.

    Raises:
        UsageError: A knob given for MADDPG, or out of its range.
    """
    from amot_mj.cli import check_range

    if s.algo != "mappo" and (s.policy != "mlp" or any(getattr(s, k) is not None
                                                       for k in NETWORK_SIZES)):
        raise UsageError("--policy, --blocks, --heads and --critic-blocks choose MAPPO's "
                         f"networks; leave them out for --algo {s.algo}")
    for name, (lo, hi) in NETWORK_SIZES.items():
        if getattr(s, name) is not None:
            check_range(name, getattr(s, name), lo, hi)
    for name, top in MAPPO_KNOBS.items():
        value = getattr(s, name)
        if value is not None:
            if s.algo != "mappo":
                raise UsageError(f"--{name} is a MAPPO setting (PPO's rollouts and epochs); "
                                 f"leave it out for --algo {s.algo}")
            check_range(name, value, 1, top)


def check_maddpg_knobs(s) -> None:
    """``--tau``, ``--train-every`` and ``--temperature``: MADDPG settings, each finite and in
    its range (an integer for ``--train-every``).

    Args:
        s: The `amot_mj.train.settings.MARLSettings`.

    Raises:
        UsageError: A knob given for MAPPO, or out of its range.
    """
    for name, (lo, hi, instead) in MADDPG_KNOBS.items():
        value = getattr(s, name)
        if value is None:
            continue
        flag = f"--{name.replace('_', '-')}"
        if s.algo != "maddpg":
            raise UsageError(f"{flag} is a MADDPG setting ({instead}); leave it out for "
                             f"--algo {s.algo}")
        whole = name == "train_every"
        ok = not isinstance(value, bool) and isinstance(value, int if whole else (int, float)) \
            and math.isfinite(value) and lo < value <= hi
        if not ok:
            raise UsageError(f"{flag} {value!r} must be "
                             + (f"an integer in 1..{hi}" if whole else f"a number in ({lo:g}, {hi:g}]"))


def check_entity(s) -> None:
    """The rules of the entity policy (``--policy entity``, or a layout distribution, which
    takes it).

    Args:
        s: The `amot_mj.train.settings.MARLSettings`.

    Raises:
        UsageError: ``--hidden`` is not a multiple of ``--heads``, or the warp backend or
            worker processes are asked for.
    """
    heads = 4 if s.heads is None else s.heads
    if s.hidden % heads:
        raise UsageError(f"--hidden {s.hidden} must be a multiple of --heads {heads} (each "
                         "attention head takes hidden / heads of the width)")
    if s.backend != "native" or s.workers:
        raise UsageError("the entity policy (the MAPPO generalist) trains on in-process native "
                         "copies; drop --backend warp and --workers")
