"""How many threads torch's small networks get: one, unless the user says otherwise.

The policies and trainers run networks of a few thousand weights on a handful of observations
per call. torch's intra-op thread pool (one thread per core by default) only oversubscribes the
cores for such work: on a loaded 2-core machine the default pool made the networks'
evaluations 1.9x (the hierarchy) to 5.2x (MADDPG) slower than one thread, while on an idle one
the two are within the noise (`amot-mj bench --eval` measures it). So every command and every policy
of `amot_mj.policies.make_policy` runs torch with one thread, unless the user has chosen:
``OMP_NUM_THREADS`` in the environment, or ``amot-mj --threads N SUBCOMMAND``.
"""

from __future__ import annotations

import os
import sys

__all__ = ["ENV", "MAX_THREADS", "chosen", "configured", "for_commands", "for_small_networks",
           "for_training"]

ENV = "OMP_NUM_THREADS"
MAX_THREADS = 1024
_done = False


def chosen() -> int | None:
    """The thread count the user chose through ``OMP_NUM_THREADS`` (None: not set)."""
    value = os.environ.get(ENV)
    if value is None or not value.strip():
        return None
    try:
        n = int(value)
    except ValueError:
        return None  # torch itself ignores a malformed value; so do we
    return n if 1 <= n <= MAX_THREADS else None


def configured() -> bool:
    """Whether this process has set its thread count (`for_commands`, `for_small_networks`)."""
    return _done


def for_commands(threads: int | None = None) -> int:
    """Before a command imports torch: ``threads`` (``--threads``) if given, else the user's
    ``OMP_NUM_THREADS``, else 1, set as ``OMP_NUM_THREADS`` (read by torch and the BLAS when they
    start, and inherited by worker processes). Returns the count."""
    global _done
    n = threads if threads is not None else (chosen() or 1)
    os.environ[ENV] = str(n)
    if "torch" in sys.modules:  # already started (a command run from Python): set it directly
        sys.modules["torch"].set_num_threads(n)
    _done = True
    return n


def for_small_networks() -> None:
    """For a policy built in a library call: torch with one thread, unless ``OMP_NUM_THREADS``
    or a command chose the count; at most once per process (a later
    ``torch.set_num_threads`` of the user's stands)."""
    global _done
    if _done:
        return
    _done = True
    if chosen() is None:
        import torch

        torch.set_num_threads(1)


def for_training() -> int:
    """A trainer's torch threads: ``AMOT_MJ_TORCH_THREADS`` if set, else the user's
    ``OMP_NUM_THREADS`` (or ``--threads``), else 1 (one thread per run lets runs share the
    cores); set, and returned."""
    import torch

    value = os.environ.get("AMOT_MJ_TORCH_THREADS")
    n = int(value) if value and value.strip().isdigit() and int(value) >= 1 else (chosen() or 1)
    torch.set_num_threads(n)
    return n
