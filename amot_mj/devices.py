"""Which compute devices exist here, and the check of a ``device`` argument (below the simulation,
the trainers and the command line, which all take one)."""

from __future__ import annotations

from amot_mj.errors import UsageError

__all__ = ["MAX_WORLDS", "check_device", "cuda_device_count"]

MAX_WORLDS = 2 ** 20  # worlds of one batch, whatever the device's memory


def cuda_device_count() -> int:
    """The CUDA devices torch or Warp can use here; 0 without asking Warp (which prints a warning
    on every start without a driver) where no CUDA driver library loads.

    Returns:
        torch's device count where torch sees CUDA, else Warp's; 0 where neither can use one.
    """
    import ctypes

    try:
        ctypes.CDLL("libcuda.so.1")
    except OSError:
        return 0
    try:
        import torch

        if torch.cuda.is_available():
            return torch.cuda.device_count()
    except Exception:  # noqa: BLE001 - a broken CUDA install counts as none
        pass
    try:
        import warp as wp

        wp.config.quiet = True
        return wp.get_cuda_device_count() if wp.is_cuda_available() else 0
    except Exception:  # noqa: BLE001 - no Warp, or no driver: no CUDA device
        return 0


def check_device(name: str, value, flag: str | None = None) -> str:
    """A ``--device``: ``cpu``, ``cuda`` or ``cuda:k``, and a CUDA device must exist here (torch
    or Warp sees it); UsageError naming the argument otherwise.

    Args:
        name: The argument's name (``device``); the flag named is ``--<name>``, with ``_`` as
            ``-``.
        value: The device to check.
        flag: The flag named in errors; None: ``--<name>``.

    Returns:
        ``value``, unchanged.

    Raises:
        UsageError: ``value`` is not ``cpu``, ``cuda`` or ``cuda:k``, or names a CUDA device this
            machine lacks.
    """
    flag = flag or f"--{name.replace('_', '-')}"
    if not isinstance(value, str) or not (value in ("cpu", "cuda") or (
            value.startswith("cuda:") and value[5:].isdigit())):
        raise UsageError(f"{flag} {value!r:.80} is not cpu, cuda or cuda:K")
    if value != "cpu":
        count = cuda_device_count()
        if (int(value[5:]) if ":" in value else 0) >= count:
            raise UsageError(f"{flag} {value}: this machine has {count} CUDA device(s); use "
                             f"{flag} cpu")
    return value
