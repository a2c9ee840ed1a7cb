"""A request, from another thread, that the training running in this process stop.

Every trainer checks `stop_requested` where it checks ``stop_after`` (after each step of the SB3
phases, after each rollout of the factored coordinator, MAPPO and MADDPG) and ends as a run
stopped by ``stop_after`` ends: a checkpoint, no final evaluation. A sweep's Ray task asks for
it when another attempt of the same training has claimed its run folder
(`amot_mj.cluster.train_task`); nothing else sets it, so a training on its own never stops
early.
"""

from __future__ import annotations

import threading

__all__ = ["clear_stop", "request_stop", "stop_requested"]

_STOP = threading.Event()


def request_stop() -> None:
    """Ask the running training to stop at its next step."""
    _STOP.set()


def stop_requested() -> bool:
    """Whether a stop was asked for (and not cleared since).

    Returns:
        True after `request_stop` until `clear_stop`.
    """
    return _STOP.is_set()


def clear_stop() -> None:
    """Forget a stop request (before and after each training of a sweep's task)."""
    _STOP.clear()
