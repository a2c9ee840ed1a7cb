"""A sweep's Ray session: the cluster's address checked (`check_address`), the tasks'
runtime_env, the session itself (`ray_session`) and its width (`slots`)."""

from __future__ import annotations

import contextlib
import os
import socket
from pathlib import Path

from amot_mj.cluster.run_store import Runs
from amot_mj.errors import UsageError

# the folder that holds amot_mj/: a source checkout's root (with pyproject.toml), or the
# site-packages of an installed package, which the tasks import as they are
SOURCE = Path(__file__).resolve().parents[2]
# what a source checkout's runtime_env leaves out (the code and the assets are what a node needs)
EXCLUDES = [".git", "/results", "/runs", "/videos", "/docs", "/tests", "/scripts", "/sweeps",
            "*.egg-info", "__pycache__", ".pytest_cache", ".ruff_cache", ".venv", "/build",
            "/dist"]


def check_address(address: str | None) -> None:
    """One clear line, within seconds, when no Ray cluster answers at ``address``."""
    if address in (None, "auto", "local"):
        return
    target = address.split("://", 1)[-1]
    host, _, port = target.rpartition(":")
    if not host or not port.isdigit():
        raise UsageError(f"--address {address!r} is not host:port (or ray://host:port, or auto)")
    try:
        socket.create_connection((host, int(port)), timeout=5).close()
    except OSError as err:
        raise UsageError(f"--address {address}: no Ray cluster answers there ({err}); start one "
                         "(`ray start --head` on its head node) or leave --address out to run "
                         "on this machine") from None


def runtime_env(runs: Runs) -> dict:
    """The tasks' runtime_env: for a storage URI, the code from this source checkout as the
    working directory (an installed package needs nothing: every node imports its own, and the
    tasks run its trainers in their own processes, `amot_mj.cluster.train_task`)."""
    env = {"env_vars": {"MUJOCO_GL": os.environ.get("MUJOCO_GL", "egl")}}
    if runs.direct:
        return {}
    if (SOURCE / "pyproject.toml").is_file() and (SOURCE / "amot_mj").is_dir():
        excludes = list(EXCLUDES)
        for p in (runs.store().local, runs.scratch and Path(runs.scratch)):
            if p is not None and Path(p).resolve().is_relative_to(SOURCE):
                excludes.append("/" + Path(p).resolve().relative_to(SOURCE).as_posix())
        env.update(working_dir=str(SOURCE), excludes=excludes)
    return env


_DEFAULTS: dict = {"address": None, "max_parallel": None}


def set_defaults(address: str | None = None, max_parallel: int | None = None) -> None:
    """The cluster (``--address``) and local width (``--max-parallel``) that a session opened
    without them uses (the report's evaluation tasks)."""
    _DEFAULTS.update(address=address, max_parallel=max_parallel)


@contextlib.contextmanager
def ray_session(runs: Runs, address: str | None = None, max_parallel: int | None = None):
    """Ray for a sweep: the running session if there is one, else a new local one (one CPU
    per training, ``max_parallel`` or this machine's cores) or the cluster at ``address``
    (defaults: `set_defaults`), shut down at the end."""
    from amot_mj.extras import import_extra

    ray = import_extra("ray", "cluster", "a sweep's Ray session")

    address = address if address is not None else _DEFAULTS["address"]
    max_parallel = max_parallel if max_parallel is not None else _DEFAULTS["max_parallel"]
    if ray.is_initialized():
        yield
        return
    if max_parallel is not None and (isinstance(max_parallel, bool) or max_parallel < 1):
        raise UsageError(f"--max-parallel {max_parallel} must be >= 1 (trainings at once)")
    check_address(address)
    try:
        # address None: a new local instance ("local"), never another session's running cluster
        ray.init(address=address or "local",
                 num_cpus=None if address else (max_parallel or os.cpu_count()),
                 include_dashboard=False, log_to_driver=False, configure_logging=False,
                 runtime_env=runtime_env(runs) or None)
    except ConnectionError as err:
        raise UsageError(f"--address {address}: cannot join the Ray cluster ({err}); start one "
                         "with `ray start --head`, or leave --address out") from None
    try:
        yield
    finally:
        ray.shutdown()


def cluster_cpus(address: str | None = None, max_parallel: int | None = None) -> int:
    """The CPUs a sweep's tasks had: ``max_parallel`` or this machine's cores for a local
    session, the cluster's CPUs at ``address`` (asked of Ray; if the cluster is gone, this
    machine's count)."""
    local = max_parallel or os.cpu_count() or 1
    if address in (None, "local"):
        return local
    from amot_mj.extras import import_extra

    ray = import_extra("ray", "cluster", "a sweep on a Ray cluster")

    try:
        ray.init(address=address, include_dashboard=False, log_to_driver=False,
                 configure_logging=False)
    except Exception:  # noqa: BLE001 - the sweep is done; its timing must not fail it
        return local
    try:
        return slots()
    finally:
        ray.shutdown()


def slots() -> int:
    """The trainings the cluster runs at once (its CPUs)."""
    from amot_mj.extras import import_extra

    ray = import_extra("ray", "cluster", "a sweep's Ray session")

    return max(1, int(ray.cluster_resources().get("CPU", 1)))
