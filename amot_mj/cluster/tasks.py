"""A sweep's Ray tasks: one training (`train_task`), one evaluation (`evaluate_task`), and
every evaluation of a batch (`evaluate_all`)."""

from __future__ import annotations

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
from pathlib import Path

from amot_mj.cluster.progress import Status
from amot_mj.cluster.run_store import Runs
from amot_mj.cluster.session import ROOT, ray_session

MAX_RETRIES = 3  # a task whose node (or worker process) died runs again, resuming
USER_ERROR = 2  # the exit status of a script's user error (`amot_mj.cli.run_main`): not retried
TAIL_LINES = 15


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
                       f"{json.loads(latest.read_text()).get('num_timesteps')}\n"
                       if latest.is_file() else "resuming (no checkpoint stored yet)\n"
                       if resume else "new run\n"))
        module = "amot_mj.commands." + job.script.removesuffix(".py")
        cmd = [sys.executable, "-m", module, *job.args, *(["--resume"] if resume else []),
               "--no-progress"]
        code = str(Path(__file__).resolve().parents[2])  # the folder that holds amot_mj/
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


def evaluate_all(items: list[dict], runs: Runs, log=print, what: str = "evaluations",
                 on_result=None) -> list:
    """Every item as a Ray task of one CPU (a local Ray is started if none runs); the results
    in the items' order. ``on_result(i, result)`` is called as each one arrives (the callers
    write it to disk then, so an interrupted evaluation keeps what it finished). The first
    failure stops the rest and raises."""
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
                if on_result is not None:
                    on_result(index[r], out[index[r]])
            status.show(f"{what} {len(items) - len(left)}/{len(items)} done, "
                        f"{time.time() - t0:.0f} s")
        status.close()
        return out
