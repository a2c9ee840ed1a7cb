"""Running a sweep on Ray: `run_sweep` (the search first, its confirmation, then the main
trainings), each training a task once its dependencies are done, with a live line of progress."""

from __future__ import annotations

from pathlib import Path

from amot_mj.errors import FileFormatError
from amot_mj.io import first_line, read_json
from amot_mj.sweep.choice import choose, rank, read_choice, read_ranking
from amot_mj.sweep.jobs import Job, executor_jobs, job_state, plan
from amot_mj.sweep.schema import SweepSpec
from amot_mj.sweep.search_spec import confirm_of
from amot_mj.sweep.trials import check_reuse, confirm_jobs, search_jobs
from amot_mj.text import plural


def run_sweep(spec: SweepSpec, runs_dir, address: str | None = None,
              max_parallel: int | None = None, log=print,
              results_dir: str | Path | None = None, phases: dict | None = None) -> dict:
    """Run every unfinished training of ``spec`` on Ray.

    With a search: the executors and the trials first, then the trials' scores on the
    selection stream; with a confirmation, the ranking (`rank`), then each method's best trials
    at the full budget and their scores; then the choice (`choose`, written under
    ``<results_dir>/search/``), then the main trainings. Each training is a task once its
    dependencies are done, the longest expected first.

    Args:
        spec: The sweep.
        runs_dir: Where the run folders live: a local folder, or a `amot_mj.cluster.Runs`
            (a ``--storage`` URI).
        address: The Ray cluster to join (``--address``); None: the one
            `amot_mj.cluster.set_defaults` gave, else a new local instance. A Ray session
            already running in this process is used as it is (`amot_mj.cluster.ray_session`).
        max_parallel: Trainings at once on a new local instance (``--max-parallel``); None:
            the default `amot_mj.cluster.set_defaults` gave, else this machine's cores.
        log: Called with each line of progress.
        results_dir: The sweep's results folder, where the search's choice is read and
            written (default ``results/<sweep name>``).
        phases: A dict that receives the wall seconds of this invocation's phases:
            ``"search"`` (the trials, the executors beside them, and their scoring),
            ``"confirmation"`` (the confirmations and their scoring, and the choice) and
            ``"main"`` (the main trainings); a phase with nothing to run is left out.

    Returns:
        {job key: its state before this run, ``"done"``, ``"partial"`` or ``"new"``}.

    Raises:
        FileFormatError: A training failed (on a user error, or after Ray's retries), ended
            without its full summary, or waits on a failed one.
    """
    import time

    from amot_mj.cluster import Runs, ray_session

    runs = Runs.coerce(runs_dir)
    root = runs.plan_root()
    results_dir = Path(results_dir or f"results/{spec.name}")
    phases = {} if phases is None else phases
    choice = read_choice(spec, results_dir)
    ranking = None if choice else read_ranking(spec, results_dir)
    on_record = choice is not None  # the search's trials ran before: their rates are on record
    stage1 = first_stage(spec, root, choice, ranking)
    main = plan(spec, root, choice) if (spec.search is None or choice) else []
    known = {j.key: j for j in stage1 + main}
    check_reuse(list(known.values()), runs)  # a trial's folder from other rules: refused first
    before = {k: job_state(j, runs) for k, j in known.items()}
    todo = [j for j in known.values() if before[j.key] != "done"]
    log(f"sweep {spec.name}: {plural(len(known), 'training')}"
        f"{'' if main or spec.search is None else ' before the search choice'}, "
        f"{len(known) - len(todo)} done, {sum(before[j.key] == 'partial' for j in todo)} to "
        f"resume, {sum(before[j.key] == 'new' for j in todo)} new"
        + ("" if runs.direct else f" (storage {runs.storage})"))
    if not todo and (main or spec.search is None):
        return before
    def add(jobs):  # jobs known once the search is scored or the choice made
        for j in jobs:
            before.setdefault(j.key, job_state(j, runs))
            state.setdefault(j.key, before[j.key])

    with ray_session(runs, address, max_parallel):
        state = dict(before)
        if spec.search is not None and not main:
            t0 = time.perf_counter()
            if confirm_of(spec) is None or ranking is None:
                _run_jobs(spec, [j for j in stage1 if state[j.key] != "done"], stage1, log, runs,
                          state)
                if confirm_of(spec) is not None:
                    ranking = rank(spec, runs, results_dir, log)
                    phases["search"] = time.perf_counter() - t0
                    t0 = time.perf_counter()
            if confirm_of(spec) is not None:
                conf = confirm_jobs(spec, root, ranking["ranking"])
                check_reuse(conf, runs)
                add(conf)
                stage1 += [j for j in conf if j.key not in {x.key for x in stage1}]
                _run_jobs(spec, [j for j in stage1 if state[j.key] != "done"], stage1, log, runs,
                          state)
            choice = choose(spec, runs, results_dir, log)
            phases["confirmation" if confirm_of(spec) is not None else "search"] = \
                time.perf_counter() - t0
            main = plan(spec, root, choice)
            add(main)
        every = stage1 + [j for j in main if j.key not in {x.key for x in stage1}]
        prior = _recorded_rates(search_jobs(spec, root), results_dir) if (
            spec.search is not None and on_record) else {}
        todo = [j for j in every if state[j.key] != "done"]
        t0 = time.perf_counter()
        _run_jobs(spec, todo, every, log, runs, state, prior)
        if todo:
            phases["main"] = time.perf_counter() - t0
    return before


def first_stage(spec: SweepSpec, root, choice: dict | None,
                ranking: dict | None = None) -> list[Job]:
    """The trainings before the main ones: the executors, and the search's trials until they
    are scored (with a confirmation: its ``ranking`` on file), then the confirmations until the
    choice is made. Once the choice is on file the search is on record (its trials' scores and
    progress copies under ``<results>``), so a sweep resumed from a storage that lacks the
    trials' folders trains the main runs only."""
    if choice:
        return executor_jobs(spec, root)
    if ranking is not None:
        return executor_jobs(spec, root) + confirm_jobs(spec, root, ranking["ranking"])
    return executor_jobs(spec, root) + search_jobs(spec, root)


def longest_first(jobs: list[Job], rates: dict) -> list[Job]:
    """``jobs`` in the order to submit them: the longest expected first (steps over its kind's
    recorded rate; a kind with no rate yet first of all, in plan order), so that the sweep's
    last minutes are not one long training on one core while the others idle."""
    def expected(j: Job) -> float:
        r = rates.get(j.kind)
        return float("inf") if not r else j.total_steps / r

    return sorted(jobs, key=expected, reverse=True)  # stable: equal ones keep plan order


def _per_kind(jobs: list[Job], read) -> dict:
    """{kind: steps per wall second} over the summaries ``read(job)`` gives (None: skipped)."""
    steps, wall = {}, {}
    for j in jobs:
        try:
            s = read(j)
        except (FileFormatError, OSError):
            continue
        if s is not None and isinstance(s.get("wall_s"), (int, float)) and s["wall_s"] > 0 \
                and isinstance(s.get("num_timesteps"), (int, float)):
            steps[j.kind] = steps.get(j.kind, 0) + s["num_timesteps"]
            wall[j.kind] = wall.get(j.kind, 0) + s["wall_s"]
    return {k: steps[k] / wall[k] for k in steps}


def _rates(jobs: list[Job], runs, state: dict) -> dict:
    """{kind: steps per wall second} of the finished trainings' recorded wall times."""
    store = runs.store()
    return _per_kind(jobs, lambda j: store.read_json(f"{runs.rel(j.run_dir)}/summary.json",
                                                     "run summary")
                     if state.get(j.key) == "done" else None)


def _recorded_rates(jobs: list[Job], results_dir: Path) -> dict:
    """{kind: steps per wall second} of the search trials on record (their summary copies under
    ``<results>/progress/``): the rates a sweep starts from once its trials' folders are gone."""
    return _per_kind(jobs, lambda j: read_json(
        Path(results_dir) / "progress" / j.key / "summary.json", "run summary"))


def _run_jobs(spec: SweepSpec, todo: list[Job], jobs: list[Job], log, runs=None,
              state: dict | None = None, prior: dict | None = None) -> None:
    """Run ``todo`` as Ray tasks, each once the jobs it depends on are done, with a live line of
    progress. A training's user error (`amot_mj.errors.AmotError`) is not retried: its log tail
    is shown and the sweep stops; one whose node (or worker process) died is retried by Ray and
    resumes."""
    from amot_mj.extras import import_extra

    ray = import_extra("ray", "cluster", "a sweep's Ray tasks")

    from amot_mj import cluster

    runs = cluster.Runs.coerce(runs if runs is not None else Path("."))
    state = state if state is not None else {j.key: job_state(j, runs) for j in jobs}
    by_key = {j.key: j for j in jobs}
    task = ray.remote(num_cpus=1, max_retries=cluster.MAX_RETRIES)(cluster.train_task)
    board = cluster.make_board()
    status = cluster.Status(log)
    rates, cores = {**(prior or {}), **_rates(jobs, runs, state)}, cluster.slots()
    refs: dict[str, object] = {}
    pending = list(todo)
    try:
        while pending or refs:
            ready = [j for j in pending if all(state.get(d) == "done" for d in j.deps)]
            for j in longest_first(ready, rates):
                pending.remove(j)
                deps = tuple(runs.rel(by_key[d].run_dir) for d in j.deps)
                refs[j.key] = task.remote(j, runs, board, deps,
                                          None if j.executors is None else runs.rel(j.executors))
                status.say(f"  queued {j.key} ({state[j.key]})")
            if not refs:
                blocked = [j.key for j in pending]
                raise FileFormatError(f"sweep {spec.name}: jobs {blocked} wait on trainings "
                                      "that failed; see their logs")
            done, _ = ray.wait(list(refs.values()), num_returns=1, timeout=2.0)
            try:
                rows = ray.get(board.snapshot.remote(), timeout=10)
            except (ray.exceptions.RayError, TimeoutError):
                rows = {}
            # a submitted task runs once it told the board; until then Ray holds it queued
            running = {k: (by_key[k], rows[k]) for k in refs if k in rows}
            waiting = pending + [by_key[k] for k in refs if k not in rows]
            status.show(cluster.status_line(sum(v == "done" for v in state.values()), running,
                                            waiting, rates, cores))
            if not done:
                continue
            key = next(k for k, r in refs.items() if r == done[0])
            job = by_key[key]
            where = runs.where(job.run_dir.parent / "logs" / (job.run_dir.name + ".log"))
            try:
                res = cluster.get(refs.pop(key))
            except ray.exceptions.RayError as err:
                raise FileFormatError(f"training {key} failed on Ray after "
                                      f"{plural(cluster.MAX_RETRIES, 'retry')} ({type(err).__name__}: "
                                      f"{first_line(err)}); see {where}; a "
                                      "rerun resumes it") from None
            if res["rc"] != 0:
                status.close()
                log(f"  {key}: the last lines of its log ({where}):")
                for line in res["tail"].splitlines():
                    log(f"    | {line}")
                if res["rc"] == cluster.USER_ERROR:
                    raise FileFormatError(f"training {key} stopped on a user error (not "
                                          f"retried): {_last_error(res['tail'])}; fix the sweep "
                                          f"file, see {where}")
                raise FileFormatError(f"training {key} failed ({_status(res['rc'])}); see "
                                      f"{where}")
            state[key] = job_state(job, runs)
            if state[key] != "done":
                raise FileFormatError(f"training {key} ended without its summary of "
                                      f"{plural(job.total_steps, 'step')}; see {where}")
            if res.get("wall_s") and res.get("steps"):
                r = rates.get(job.kind)
                rates[job.kind] = res["steps"] / res["wall_s"] if r is None else \
                    0.5 * (r + res["steps"] / res["wall_s"])
            status.say(f"  finished {key}")
    finally:
        status.close()


def _status(rc: int) -> str:
    return {-1: "superseded by another attempt", 1: "an error; its traceback is in the log"}.get(
        rc, f"status {rc}")


def _last_error(tail: str) -> str:
    lines = [x for x in tail.splitlines() if x.startswith("error:")]
    return lines[-1][len("error:"):].strip() if lines else "see its log"
