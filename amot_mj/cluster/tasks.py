"""A sweep's Ray tasks: one training (`train_task`), one evaluation (`evaluate_task`), and
every evaluation of a batch (`evaluate_all`)."""

from __future__ import annotations

import contextlib
import os
import shutil
import socket
import sys
import tempfile
import threading
import time
import traceback
import uuid
from pathlib import Path

from amot_mj.cluster.progress import Status
from amot_mj.cluster.run_store import Runs
from amot_mj.cluster.session import SOURCE, ray_session

MAX_RETRIES = 3  # a task whose node (or worker process) died runs again, resuming
USER_ERROR = 2  # the status of a training's user error (`amot_mj.cli.run_main`): not retried
SUPERSEDED = -1  # the status of an attempt whose run another attempt has claimed
TAIL_LINES = 15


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


def _steps(run_dir: Path, per_step: int) -> int:
    """A training's newest steps: its progress log's last row, or its newest checkpoint where
    the log is not flushed yet."""
    from amot_mj.io import read_json

    steps = _last_steps(run_dir / "progress.csv", per_step)
    try:
        steps = max(steps, int(read_json(run_dir / "checkpoints" / "latest.json",
                                         "checkpoint record")["num_timesteps"]))
    except (ValueError, KeyError, TypeError):
        pass
    return steps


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
    """This node's Ray id (its first 8 characters), or the host name outside Ray (asking Ray
    there would start a local instance)."""
    try:
        import ray

        if ray.is_initialized():
            return ray.get_runtime_context().get_node_id()[:8]
    except Exception:  # noqa: BLE001 - outside Ray
        pass
    return socket.gethostname()


def _usable_cwd() -> None:
    """Enter this worker's working directory again where it was removed under it. Several Ray
    nodes on one machine share the runtime_env's unpacked code folder, and a node that stops or
    starts may replace it: the process's working directory is then gone, and every import that
    searches the relative entry of ``sys.path`` fails with a bare "[Errno 2] No such file or
    directory". The folder of the same name (the code this worker imports), else the temporary
    folder, is entered instead."""
    try:
        os.getcwd()
    except FileNotFoundError:
        os.chdir(SOURCE if SOURCE.is_dir() else tempfile.gettempdir())


class _Watch(threading.Thread):
    """Beside a training in this process: every second its newest steps and rate to the board;
    every ``upload_every`` seconds the run folder to the storage (`amot_mj.storage.Mirror`).
    When another attempt has claimed the run (`Superseded`), or an upload fails, it stops
    uploading and asks the training to stop (`amot_mj.runtime.stop`)."""

    def __init__(self, job, run_dir: Path, board, mirror, every: float):
        super().__init__(name=f"amot-mj watch {job.key}", daemon=True)
        self.job, self.run_dir, self.board, self.mirror, self.every = \
            job, run_dir, board, mirror, every
        self.done = threading.Event()
        self.superseded, self.error = False, None

    def run(self) -> None:
        from amot_mj.runtime.stop import request_stop
        from amot_mj.storage import Superseded

        first, t_first, last_up = None, time.time(), time.time()
        while not self.done.wait(1.0):
            steps = _steps(self.run_dir, self.job.per_step)
            if first is None and steps:
                first, t_first = steps, time.time()
            if self.board is not None:
                rate = (steps - first) / (time.time() - t_first) if first is not None and \
                    time.time() > t_first + 1 and steps > first else None
                self.board.report.remote(self.job.key, {"steps": steps, "rate": rate,
                                                        "node": _node()})
            if self.mirror is not None and time.time() - last_up >= self.every:
                try:
                    self.mirror.tick()
                except Superseded:
                    self.superseded = True
                except Exception as err:  # noqa: BLE001 - raised again by the task
                    self.error = err
                if self.superseded or self.error is not None:
                    request_stop()
                    return
                last_up = time.time()

    def finish(self) -> None:
        """Stop watching (after the training returned) and wait for the thread."""
        self.done.set()
        self.join()


@contextlib.contextmanager
def _output_to(log: Path):
    """Everything this process writes while the block runs, Python's and the native libraries'
    (file descriptors 1 and 2), appended to ``log``; then as before."""
    for stream in (sys.stdout, sys.stderr):
        with contextlib.suppress(Exception):
            stream.flush()
    f = open(log, "a", buffering=1)  # noqa: SIM115 - closed below
    saved = []
    try:
        for fd in (1, 2):
            with contextlib.suppress(OSError):  # a process without that descriptor
                saved.append((fd, os.dup(fd)))
                os.dup2(f.fileno(), fd)
        with contextlib.redirect_stdout(f), contextlib.redirect_stderr(f):
            yield f
    finally:
        f.flush()
        for fd, copy in saved:
            os.dup2(copy, fd)
            os.close(copy)
        f.close()


def _train(job, settings) -> int:
    """Run the job's trainer with ``settings`` in this process; its status: 0, `USER_ERROR`
    (a user error, one line ``error: ...``, mapped as the command line maps it:
    `amot_mj.cli.run_main`) or 1 (anything else, with its traceback)."""
    from amot_mj.cli import run_main
    from amot_mj.trainers import run

    def main(_argv) -> int:
        run(job.trainer, settings)
        return 0

    try:
        return run_main(main)
    except Exception:  # noqa: BLE001 - a bug: its traceback goes to the log
        traceback.print_exc()
        return 1


def train_task(job, runs: Runs, board=None, deps: tuple[str, ...] = (),
               executors: str | None = None) -> dict:
    """Run one training (a `amot_mj.sweep.Job`) to its end, in this process (`amot_mj.trainers`
    with the job's settings); returns its status (0, `USER_ERROR`, 1 for a bug, `SUPERSEDED`),
    the tail of this attempt's log, and its summary's wall time and steps.

    The training's output goes to its log (``<run parent>/logs/<run>.log``), and a thread beside
    it reports its steps to ``board``. ``runs.direct``: the run folder is written in place and
    resumed when partial. Otherwise the task downloads the folders ``deps`` and the stored part
    of its own run into a fresh scratch folder, resumes it if it holds a run, trains there,
    uploads the folder while it trains (`amot_mj.storage.Mirror`; another attempt's claim stops
    the training) and removes the scratch folder at the end."""
    _usable_cwd()  # before anything imports
    from amot_mj.io import read_json
    from amot_mj.runtime.stop import clear_stop
    from amot_mj.storage import Mirror, Superseded, fetch

    key = job.key
    start = time.time()
    if board is not None:
        board.report.remote(key, {"steps": 0, "rate": None, "node": _node()})
    os.environ.setdefault("MUJOCO_GL", "egl")
    scratch = mirror = None
    if runs.direct:
        run_dir = Path(job.run_dir)
        log = run_dir.parent / "logs" / f"{run_dir.name}.log"
        log.parent.mkdir(parents=True, exist_ok=True)
        settings = job.to_run()
    else:
        store = runs.store()
        rel = runs.rel(job.run_dir)
        token = uuid.uuid4().hex
        scratch = _scratch_root(runs) / f"{key.replace('/', '.')}-{token[:8]}"
        shutil.rmtree(scratch, ignore_errors=True)
        scratch.mkdir(parents=True)
        parent = Path(rel).parent.as_posix()
        log_rel = f"{parent}/logs/{Path(rel).name}.log"
        log = scratch / log_rel
        mirror = Mirror(store, scratch / rel, rel, executors, log, log_rel,
                        owner_rel=f"{parent}/logs/{Path(rel).name}.owner", token=token,
                        lease_group=runs.driver or "sweep",  # the run's lease, renewed by tick
                        lease_timeout=max(300.0, 4 * runs.upload_every))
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
                       f"{read_json(latest, 'checkpoint record').get('num_timesteps')}\n"
                       if latest.is_file() else "resuming (no checkpoint stored yet)\n"
                       if resume else "new run\n"))
        # the planned folders are relative to the storage root: here, under the scratch folder
        moved = {"runs_dir": str(scratch / job.settings.runs_dir)}
        if job.executors is not None:
            moved["executors"] = str(scratch / job.executors)
        settings = job.to_run(resume, **moved)
    offset = log.stat().st_size if log.is_file() else 0
    watch = _Watch(job, run_dir, board, mirror, runs.upload_every)
    clear_stop()
    try:
        with _output_to(log):
            watch.start()
            try:
                rc = _train(job, settings)
            finally:
                watch.finish()
    finally:
        clear_stop()
    if watch.superseded:
        shutil.rmtree(scratch, ignore_errors=True)
        return {"rc": SUPERSEDED, "tail": "superseded by another attempt", "node": _node(),
                "wall_s": None, "steps": None}
    if watch.error is not None:
        shutil.rmtree(scratch, ignore_errors=True)
        raise watch.error  # an upload failed: Ray retries the task, which resumes
    if mirror is not None:
        with open(log, "a") as f:
            f.write(f"[sweep] exit status {rc} after {time.time() - start:.0f} s\n")
        try:
            mirror.final()
        except Superseded:
            rc = SUPERSEDED
    summary = run_dir / "summary.json"
    out = {"rc": rc, "tail": _tail(log, offset), "node": _node(), "wall_s": None, "steps": None}
    if summary.is_file():
        s = read_json(summary, "run summary")
        out.update(wall_s=s.get("wall_s"), steps=s.get("num_timesteps"))
    if board is not None:
        board.drop.remote(key)
    if scratch is not None:
        shutil.rmtree(scratch, ignore_errors=True)
    return out


def evaluate_task(item: dict, runs: Runs) -> dict:
    """One evaluation (`amot_mj.evaluate.evaluate`) of ``item``: method, preset,
    episode_steps, episodes, split, the run folder ``run`` (None for an untrained method) with
    its ``executors``, and optional config overrides ``set`` (a column's events). From storage,
    the run is first downloaded (less its checkpoints)."""
    _usable_cwd()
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
        over = dict(item.get("set") or {})
        if item.get("episode_steps") is not None:
            over["episode_steps"] = item["episode_steps"]
        return evaluate(load_config(item["preset"], **over), item["method"], item["episodes"],
                        path=path, progress=False, split=item["split"])
    finally:
        if scratch is not None:
            shutil.rmtree(scratch, ignore_errors=True)


def get(ref):
    """``ray.get``, with a user error raised in a task raised again as itself (one line)."""
    from amot_mj.extras import import_extra

    ray = import_extra("ray", "cluster", "a sweep's Ray tasks")

    from amot_mj.errors import AmotError

    try:
        return ray.get(ref)
    except ray.exceptions.RayTaskError as err:
        cause = getattr(err, "cause", None)
        if isinstance(cause, (AmotError, FileNotFoundError, FileExistsError)):
            raise cause from None
        raise


def evaluate_all(items: list[dict], runs: Runs, log=print, what: str = "evaluations",
                 on_result=None) -> list:
    """Every item as a Ray task of one CPU (a local Ray is started if none runs); the results
    in the items' order. ``on_result(i, result)`` is called as each one arrives (the callers
    write it to disk then, so an interrupted evaluation keeps what it finished). The first
    failure stops the rest and raises."""
    if not items:
        return []
    from amot_mj.extras import import_extra

    ray = import_extra("ray", "cluster", "a sweep's evaluations (Ray tasks)")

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
                if on_result is not None:
                    on_result(index[r], out[index[r]])
            status.show(f"{what} {len(items) - len(left)}/{len(items)} done, "
                        f"{time.time() - t0:.0f} s")
        status.close()
        return out
