"""Which compute devices exist here, and the check of a ``device`` argument (below the simulation,
the trainers and the command line, which all take one)."""

from __future__ import annotations

from amot_mj.errors import UsageError

__all__ = ["MAX_WORLDS", "MEMORY_FACTOR", "check_device", "check_world_memory",
           "cuda_device_count", "free_memory", "import_warp", "world_bytes_at_least"]

MAX_WORLDS = 2 ** 20  # worlds of one batch, whatever the device's memory
# Bytes a world takes beyond MuJoCo Warp's own data (its arrays, summed from a one-world probe):
# the step's temporaries and the env's tensors (sensing's (n, n, m) angles among them); a batch
# is refused unless MEMORY_FACTOR x its data fits in the device's free memory.
MEMORY_FACTOR = 4
# Arrays MuJoCo Warp's Data holds for every world, float32 (4 bytes), as (field, size of the
# model it scales with, floats per unit): a lower bound of a world's bytes that needs no Warp
# (tests/test_batched.py checks each field against a one-world probe).
WORLD_ARRAYS = (
    *((f, "nbody", k) for f, k in (("xpos", 3), ("xquat", 4), ("xipos", 3), ("xiquat", 4),
                                   ("subtree_com", 3), ("subtree_linvel", 3),
                                   ("subtree_angmom", 3), ("cinert", 10), ("crb", 10),
                                   ("cvel", 6), ("cacc", 6), ("cfrc_int", 6), ("cfrc_ext", 6),
                                   ("xfrc_applied", 6))),
    ("xanchor", "njnt", 3), ("xaxis", "njnt", 3),
    ("geom_xpos", "ngeom", 3), ("geom_xquat", "ngeom", 4),
    ("cam_xpos", "ncam", 3), ("cam_xmat", "ncam", 9),
    ("site_xpos", "nsite", 3), ("site_xquat", "nsite", 4),
    ("mocap_pos", "nmocap", 3), ("mocap_quat", "nmocap", 4),
    ("qpos", "nq", 1), ("cdof", "nv", 6), ("cdof_dot", "nv", 6),
    *((f, "nv", 1) for f in ("qvel", "qacc", "qacc_warmstart", "qacc_smooth", "qfrc_applied",
                             "qfrc_bias", "qfrc_spring", "qfrc_damper", "qfrc_passive",
                             "qfrc_actuator", "qfrc_smooth", "qfrc_constraint", "qfrc_inverse")),
    *((f, "nu", 1) for f in ("ctrl", "actuator_force", "actuator_length", "actuator_velocity",
                             "actuator_moment")),
)


def import_warp():
    """Import MuJoCo Warp.

    Returns:
        ``(warp, mujoco_warp)``.

    Raises:
        ImportError: They are not installed; the message names the extra to install.
    """
    from amot_mj.extras import import_extra

    wp = import_extra("warp", "gpu", "BatchedMultiCameraEnv (MuJoCo Warp)")
    mjw = import_extra("mujoco_warp", "gpu", "BatchedMultiCameraEnv (MuJoCo Warp)")
    return wp, mjw


def free_memory(device: str) -> int:
    """The memory free on a device.

    Args:
        device: ``cpu`` (this host: MemAvailable of /proc/meminfo, without importing Warp where
            that file exists) or a CUDA device (Warp's count).

    Returns:
        Free bytes.
    """
    if device == "cpu":
        try:
            with open("/proc/meminfo") as f:
                for line in f:
                    if line.startswith("MemAvailable:"):
                        return int(line.split()[1]) * 1024
        except OSError:
            pass
    wp, _ = import_warp()
    return int(wp.get_device(device).free_memory)


def world_bytes_at_least(model) -> int:
    """A lower bound of the bytes MuJoCo Warp's data takes for one world of ``model``.

    Args:
        model: The compiled ``mujoco.MjModel``.

    Returns:
        4 bytes for every float of `WORLD_ARRAYS` (MuJoCo Warp holds more: contacts,
        constraints, temporaries).
    """
    return 4 * sum(getattr(model, size) * k for _, size, k in WORLD_ARRAYS)


def check_world_memory(model, num_worlds: int, device: str, per_world: int | None = None,
                       free: int | None = None) -> None:
    """Refuse a batch whose worlds cannot fit in the device's free memory.

    Args:
        model: The compiled ``mujoco.MjModel`` every world copies.
        num_worlds: The batch's worlds.
        device: ``cpu`` or a CUDA device.
        per_world: A world's bytes in MuJoCo Warp's data, summed from a probe; None: the lower
            bound `world_bytes_at_least`, checked before Warp is imported (on ``cpu`` only, where
            the free memory needs no Warp; elsewhere nothing is checked).
        free: Free bytes on ``device``; None: `free_memory`.

    Raises:
        UsageError: ``MEMORY_FACTOR`` x the worlds' bytes exceed the free memory.
    """
    from amot_mj.text import plural

    if per_world is None and device != "cpu" and free is None:
        return
    exact = per_world is not None
    per_world = per_world if exact else world_bytes_at_least(model)
    need, free = MEMORY_FACTOR * per_world * num_worlds, free_memory(device) if free is None \
        else free
    if need > free:
        fit = max(free // (MEMORY_FACTOR * per_world), 1)
        raise UsageError(
            f"num_worlds={num_worlds} needs {'about' if exact else 'at least'} "
            f"{need / 2 ** 30:.2f} GiB on {device} ({MEMORY_FACTOR} x "
            f"{'' if exact else 'at least '}{per_world} bytes a world), more than the "
            f"{free / 2 ** 30:.2f} GiB free; " + (f"use at most {plural(fit, 'world')}" if exact
                                                  else f"at most {plural(fit, 'world')} could "
                                                  "fit (fewer by the exact count, from MuJoCo "
                                                  "Warp); use fewer"))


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
            from amot_mj.text import plural

            raise UsageError(f"{flag} {value}: this machine has "
                             f"{plural(count, 'CUDA device')}; use {flag} cpu")
    return value
