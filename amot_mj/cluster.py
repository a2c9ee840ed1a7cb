"""A sweep's Ray side: where run folders live (`Runs`), the Ray session, the training and
evaluation tasks, and the live progress line.

Two ways to hold run folders:

* a local ``--runs`` folder (the default, ``runs/``): every training writes its run folder there
  in place, as a subprocess of its task; every node must see that folder at the same path;
* a ``--storage`` URI (`amot_mj.storage`): no node shares a filesystem. The code reaches the
  workers through Ray's ``runtime_env`` (the repository as ``working_dir``, or the installed
  package); each training runs in its own node-local scratch folder, downloads what it needs,
  uploads its run folder as it trains, and is retried by Ray (``max_retries``) if its node dies,
  resuming from its last uploaded checkpoint.

Evaluations (the search's trial scores, every run's evaluation and validation, the diagnostic
rows) are tasks too, one CPU each; the driver only writes their JSON, the tables and figures.
"""

from __future__ import annotations

import contextlib
import ctypes
import os
import shutil
import signal
import socket
import subprocess
import sys
import tempfile
import time
import uuid
from dataclasses import dataclass
from pathlib import Path

from amot_mj.errors import UsageError

ROOT = Path(__file__).resolve().parents[1]
MAX_RETRIES = 3  # a task whose node (or worker process) died runs again, resuming
USER_ERROR = 2  # the exit status of a script's user error (`amot_mj.cli.run_main`): not retried
TAIL_LINES = 15
# what a source checkout's runtime_env leaves out (the code and the assets are what a node needs)
EXCLUDES = [".git", "/results", "/runs", "/videos", "/docs", "/tests", "/scripts", "/sweeps",
            "*.egg-info", "__pycache__", ".pytest_cache", ".ruff_cache", ".venv", "/build",
            "/dist"]


@dataclass
class Runs:
    """Where a sweep's run folders live, and how its tasks reach them.

    ``storage`` None: the local folder ``local`` (absolute), written in place. Otherwise the
    canonical storage URI; ``scratch`` is each node's scratch root (default: its temp folder),
    ``upload_every`` the seconds between a training's uploads."""

    local: Path | None = None
    storage: str | None = None
    scratch: str | None = None
    upload_every: float = 30.0

    @classmethod
    def at(cls, runs=None, storage=None, scratch=None, upload_every: float = 30.0,
           cwd=None) -> Runs:
        """From the command line's ``--runs`` / ``--storage``: relative paths are made absolute
        against ``cwd`` (default: this process's), so every task means the same folder."""
        from amot_mj.storage import canonical

        if runs is not None and storage is not None:
            raise UsageError("give --runs (a folder every node sees) or --storage (a folder or "
                             "URI that tasks upload to), not both")
        if scratch is not None and storage is None:
            raise UsageError("--scratch is where trainings work before they upload to "
                             "--storage; give --storage too")
        if upload_every <= 0:
            raise UsageError(f"--upload-every {upload_every} must be > 0 seconds")
        base = Path(cwd or os.getcwd())
        if storage is not None:
            if scratch is not None:  # the same path on every node, as the driver means it
                scratch = str(Path(scratch).expanduser() if Path(scratch).expanduser()
                              .is_absolute() else base / scratch)
            return cls(storage=canonical(storage, base), scratch=scratch,
                       upload_every=float(upload_every))
        local = Path(runs or "runs").expanduser()
        return cls(local=(local if local.is_absolute() else base / local).resolve())

    @classmethod
    def coerce(cls, runs) -> Runs:
        """A `Runs`, or a local folder (str or Path) as one."""
        return runs if isinstance(runs, Runs) else cls.at(runs=runs)

    @property
    def direct(self) -> bool:
        """Run folders in a local folder, written in place (no storage URI)."""
        return self.storage is None

    def store(self):
        """The `amot_mj.storage.RunStore` of these run folders (a local one for ``--runs``)."""
        from amot_mj.storage import RunStore

        return RunStore(self.storage if self.storage else self.local)

    def plan_root(self) -> Path:
        """The ``runs_dir`` to plan jobs with: the local folder, or '.' (paths relative to the
        storage root, and to a task's scratch folder)."""
        return self.local if self.direct else Path(".")

    def rel(self, path) -> str:
        """A planned run folder as a path relative to the storage root."""
        path = Path(path)
        if self.direct and path.is_absolute():
            path = path.relative_to(self.local)
        return path.as_posix()

    def where(self, path) -> str:
        """A planned run folder as the user finds it (for messages)."""
        return str(path) if self.direct else self.store().url(self.rel(path))


# ----------------------------------------------------------------------------- Ray session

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
    working directory (an installed package needs nothing: every node imports its own)."""
    env = {"env_vars": {"MUJOCO_GL": os.environ.get("MUJOCO_GL", "egl")}}
    if runs.direct:
        return {}
    if (ROOT / "pyproject.toml").is_file() and (ROOT / "amot_mj").is_dir():
        excludes = list(EXCLUDES)
        for p in (runs.store().local, runs.scratch and Path(runs.scratch)):
            if p is not None and Path(p).resolve().is_relative_to(ROOT):
                excludes.append("/" + Path(p).resolve().relative_to(ROOT).as_posix())
        env.update(working_dir=str(ROOT), excludes=excludes)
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
    import ray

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


def slots() -> int:
    """The trainings the cluster runs at once (its CPUs)."""
    import ray

    return max(1, int(ray.cluster_resources().get("CPU", 1)))


# ----------------------------------------------------------------------------- progress

class Board:
    """A Ray actor the tasks tell their progress (key -> steps, rate, node)."""

    def __init__(self):
        self.rows: dict[str, dict] = {}

    def report(self, key: str, row: dict) -> None:
        """A running training's newest steps and rate."""
        self.rows[key] = row

    def drop(self, key: str) -> None:
        """A training ended."""
        self.rows.pop(key, None)

    def snapshot(self) -> dict:
        """Every running training's row."""
        return dict(self.rows)


def make_board():
    """The progress board, on the driver's node (it lives as long as the driver)."""
    import ray
    from ray.util.scheduling_strategies import NodeAffinitySchedulingStrategy

    here = ray.get_runtime_context().get_node_id()
    return ray.remote(num_cpus=0, max_restarts=-1)(Board).options(
        scheduling_strategy=NodeAffinitySchedulingStrategy(here, soft=True)).remote()


def _fmt_s(s: float) -> str:
    s = int(round(s))
    return f"{s // 3600}h{s % 3600 // 60:02d}m" if s >= 3600 else f"{s // 60}m{s % 60:02d}s"


def _fmt_n(n: float) -> str:
    return f"{n / 1e6:.1f}M" if n >= 1e6 else f"{n / 1e3:.1f}k" if n >= 1e4 else f"{n:.0f}"


class Status:
    """The live line: trainings done / running / queued, each running training's steps and
    rate, and an ETA from the recorded wall times. Rewritten in place on a terminal; elsewhere
    printed every ``every`` seconds."""

    def __init__(self, log=print, stream=None, every: float = 60.0):
        self.log, self.stream = log, stream or sys.stderr
        self.tty = hasattr(self.stream, "isatty") and self.stream.isatty()
        self.every, self.last, self.shown = every, 0.0, ""

    def say(self, msg: str) -> None:
        """A log line, above the live line."""
        if self.tty and self.shown:
            self.stream.write("\r\x1b[K")
        self.log(msg)
        if self.tty and self.shown:
            self.stream.write(self.shown)
            self.stream.flush()

    def show(self, line: str) -> None:
        """Draw the live line (on a terminal) or print it (at most every ``every`` s)."""
        if self.tty:
            self.shown = line[: shutil.get_terminal_size((160, 20)).columns - 1]
            self.stream.write("\r\x1b[K" + self.shown)
            self.stream.flush()
        elif time.monotonic() - self.last >= self.every:
            self.last = time.monotonic()
            self.log(line)

    def close(self) -> None:
        """Clear the live line."""
        if self.tty and self.shown:
            self.stream.write("\r\x1b[K")
            self.stream.flush()
            self.shown = ""


def eta(queued: list, running: dict, rates: dict, cores: int) -> float | None:
    """Seconds left: each unfinished training's steps left at its own rate (running) or its
    script's recorded rate (steps per wall second of finished trainings), spread over
    ``cores``; None while a script has no rate yet."""
    total = 0.0
    for job in queued:
        r = rates.get(job.script)
        if not r:
            return None
        total += job.total_steps / r
    for job, row in running.values():
        r = row.get("rate") or rates.get(job.script)
        if not r:
            return None
        total += max(0, job.total_steps - row.get("steps", 0)) / r
    return total / max(1, cores)


def status_line(done: int, running: dict, queued: list, rates: dict, cores: int) -> str:
    """``trainings 3 done, 2 running, 5 queued | key 1.2k/4.0k 31/s, ... | ETA 4m10s``."""
    parts = []
    for key, (job, row) in sorted(running.items()):
        steps = row.get("steps", 0)
        rate = row.get("rate")
        parts.append(f"{key} {_fmt_n(steps)}/{_fmt_n(job.total_steps)}"
                     + (f" {rate:.0f}/s" if rate else ""))
    left = eta(queued, running, rates, cores)
    return (f"trainings {done} done, {len(running)} running, {len(queued)} queued"
            + (" | " + ", ".join(parts) if parts else "")
            + f" | ETA {'?' if left is None else _fmt_s(left)}")


# ----------------------------------------------------------------------------- tasks

def _die_with_parent() -> None:  # pragma: no cover - runs in the child before exec
    """The training dies with its task's worker (a lost node leaves no orphan)."""
    try:
        ctypes.CDLL("libc.so.6", use_errno=True).prctl(1, signal.SIGKILL)  # PR_SET_PDEATHSIG
    except (OSError, AttributeError):
        pass


def _last_steps(progress: Path, per_step: int) -> int:
    """The steps of the last row of a progress.csv (in the job's units), or 0."""
    try:
        with open(progress, "rb") as f:
            f.seek(0, 2)
            f.seek(max(0, f.tell() - 512))
            lines = f.read().decode(errors="replace").strip().splitlines()
        return int(float(lines[-1].split(",")[0])) // max(1, per_step) if len(lines) > 1 else 0
    except (OSError, ValueError, IndexError):
        return 0


def _tail(log: Path, start: int) -> str:
    try:
        with open(log, "rb") as f:
            f.seek(start)
            text = f.read().decode(errors="replace")
    except OSError:
        return ""
    return "\n".join(text.strip().splitlines()[-TAIL_LINES:])


def _scratch_root(runs: Runs) -> Path:
    root = runs.scratch or os.environ.get("AMOT_MJ_SCRATCH") or \
        os.path.join(tempfile.gettempdir(), "amot-mj-scratch")
    return Path(root).expanduser().resolve()


def _node() -> str:
    try:
        import ray

        return ray.get_runtime_context().get_node_id()[:8]
    except Exception:  # noqa: BLE001 - outside Ray
        return socket.gethostname()


def train_task(job, runs: Runs, board=None, deps: tuple[str, ...] = (),
               executors: str | None = None) -> dict:
    """Run one training (a `amot_mj.sweep.Job`) to its end; returns its exit status, the tail
    of this attempt's log, and its summary's wall time and steps.

    ``runs.direct``: the script writes its run folder in place. Otherwise the task downloads
    the folders ``deps`` and the stored part of its own run into a fresh scratch folder,
    resumes it if it holds a run, trains there as a subprocess, uploads the folder while it
    trains (`amot_mj.storage.Mirror`), and removes the scratch folder at the end."""
    import json

    from amot_mj.storage import Mirror, Superseded, fetch

    key = job.key
    start = time.time()
    if board is not None:
        board.report.remote(key, {"steps": 0, "rate": None, "node": _node()})
    env = {**os.environ, "MUJOCO_GL": os.environ.get("MUJOCO_GL", "egl")}
    if runs.direct:
        run_dir = Path(job.run_dir)
        log = run_dir.parent / "logs" / f"{run_dir.name}.log"
        log.parent.mkdir(parents=True, exist_ok=True)
        cmd, cwd, scratch, mirror = job.command(), ROOT, None, None
    else:
        store = runs.store()
        rel = runs.rel(job.run_dir)
        token = uuid.uuid4().hex
        scratch = _scratch_root(runs) / f"{key.replace('/', '.')}-{token[:8]}"
        shutil.rmtree(scratch, ignore_errors=True)
        (scratch / "tmp").mkdir(parents=True)
        parent = Path(rel).parent.as_posix()
        log_rel = f"{parent}/logs/{Path(rel).name}.log"
        log = scratch / log_rel
        mirror = Mirror(store, scratch / rel, rel, executors, log, log_rel,
                        owner_rel=f"{parent}/logs/{Path(rel).name}.owner", token=token)
        mirror.claim()  # an earlier attempt, on a node given up for dead, stops uploading
        run_dir = fetch(store, scratch, rel, list(deps), executors_rel=executors)
        log.parent.mkdir(parents=True, exist_ok=True)
        if store.is_file(log_rel):
            log.write_bytes(store.read_bytes(log_rel))
        mirror.mark_present()
        resume = (run_dir / "config.json").is_file()
        latest = run_dir / "checkpoints" / "latest.json"
        with open(log, "a") as f:
            f.write(f"[sweep] attempt on node {_node()}: "
                    + (f"resuming from the stored checkpoint "
                       f"{json.loads(latest.read_text()).get('num_timesteps')}\n"
                       if latest.is_file() else "resuming (no checkpoint stored yet)\n"
                       if resume else "new run\n"))
        module = "amot_mj.commands." + job.script.removesuffix(".py")
        cmd = [sys.executable, "-m", module, *job.args, *(["--resume"] if resume else []),
               "--no-progress"]
        code = str(Path(__import__("amot_mj").__file__).resolve().parents[1])
        env.update(PYTHONPATH=os.pathsep.join([code, *filter(None, [env.get("PYTHONPATH")])]),
                   TMPDIR=str(scratch / "tmp"))
        cwd = scratch
    offset = log.stat().st_size if log.is_file() else 0
    with open(log, "a") as f:
        proc = subprocess.Popen(cmd, stdout=f, stderr=subprocess.STDOUT, cwd=cwd, env=env,
                                preexec_fn=_die_with_parent)
        first, t_first, last_up = None, time.time(), time.time()
        while proc.poll() is None:
            time.sleep(1.0)
            steps = _last_steps(run_dir / "progress.csv", job.per_step)
            try:  # the newest checkpoint, where the progress log is not flushed yet
                steps = max(steps, int(json.loads((run_dir / "checkpoints" / "latest.json")
                                                  .read_text())["num_timesteps"]))
            except (OSError, ValueError, KeyError, TypeError):
                pass
            if first is None and steps:
                first, t_first = steps, time.time()
            if board is not None:
                rate = (steps - first) / (time.time() - t_first) if first is not None and \
                    time.time() > t_first + 1 and steps > first else None
                board.report.remote(key, {"steps": steps, "rate": rate, "node": _node()})
            if mirror is not None and time.time() - last_up >= runs.upload_every:
                try:
                    mirror.tick()
                except Superseded:
                    proc.kill()
                    proc.wait()
                    shutil.rmtree(scratch, ignore_errors=True)
                    return {"rc": -1, "tail": "superseded by another attempt", "node": _node(),
                            "wall_s": None, "steps": None}
                last_up = time.time()
        rc = proc.wait()
    if mirror is not None:
        with open(log, "a") as f:
            f.write(f"[sweep] exit status {rc} after {time.time() - start:.0f} s\n")
        try:
            mirror.final()
        except Superseded:
            rc = -1
    summary = run_dir / "summary.json"
    out = {"rc": rc, "tail": _tail(log, offset), "node": _node(), "wall_s": None, "steps": None}
    if summary.is_file():
        s = json.loads(summary.read_text())
        out.update(wall_s=s.get("wall_s"), steps=s.get("num_timesteps"))
    if board is not None:
        board.drop.remote(key)
    if scratch is not None:
        shutil.rmtree(scratch, ignore_errors=True)
    return out


def evaluate_task(item: dict, runs: Runs) -> dict:
    """One evaluation (`amot_mj.evaluate.evaluate`) of ``item``: method, preset,
    episode_steps, episodes, split, and the run folder ``run`` (None for an untrained method)
    with its ``executors``. From storage, the run is first downloaded (less its checkpoints)."""
    from amot_mj.config import load_config
    from amot_mj.evaluate import evaluate
    from amot_mj.storage import SKIP_FOR_EVALUATION, fetch

    path, scratch = item.get("run"), None
    if path is not None and not runs.direct:
        scratch = _scratch_root(runs) / f"eval-{uuid.uuid4().hex[:12]}"
        deps = [item["executors"]] if item.get("executors") else []
        path = fetch(runs.store(), scratch, item["run"], deps, skip=SKIP_FOR_EVALUATION,
                     executors_rel=item.get("executors"))
    try:
        over = {} if item.get("episode_steps") is None else \
            {"episode_steps": item["episode_steps"]}
        return evaluate(load_config(item["preset"], **over), item["method"], item["episodes"],
                        path=path, progress=False, split=item["split"])
    finally:
        if scratch is not None:
            shutil.rmtree(scratch, ignore_errors=True)


def get(ref):
    """``ray.get``, with a user error raised in a task raised again as itself (one line)."""
    import ray

    from amot_mj.errors import AmotError

    try:
        return ray.get(ref)
    except ray.exceptions.RayTaskError as err:
        cause = getattr(err, "cause", None)
        if isinstance(cause, (AmotError, FileNotFoundError, FileExistsError)):
            raise cause from None
        raise


def evaluate_all(items: list[dict], runs: Runs, log=print, what: str = "evaluations") -> list:
    """Every item as a Ray task of one CPU (a local Ray is started if none runs); the results
    in the items' order. The first failure stops the rest and raises."""
    if not items:
        return []
    import ray

    with ray_session(runs):
        task = ray.remote(num_cpus=1, max_retries=MAX_RETRIES)(evaluate_task)
        refs = [task.remote(item, runs) for item in items]
        index = {r: i for i, r in enumerate(refs)}
        out, left, t0 = [None] * len(items), list(refs), time.time()
        status = Status(log)
        while left:
            done, left = ray.wait(left, num_returns=1, timeout=5.0)
            for r in done:
                out[index[r]] = get(r)
            status.show(f"{what} {len(items) - len(left)}/{len(items)} done, "
                        f"{time.time() - t0:.0f} s")
        status.close()
        return out
