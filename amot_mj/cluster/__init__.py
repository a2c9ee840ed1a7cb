"""A sweep's Ray side: where run folders live (`Runs`), the Ray session, the training and
evaluation tasks, and the live progress line.

Two ways to hold run folders:

* a local ``--runs`` folder (the default, ``runs/``): every training writes its run folder there
  in place; every node must see that folder at the same path;
* a ``--storage`` URI (`amot_mj.storage`): no node shares a filesystem. The code reaches the
  workers through Ray's ``runtime_env`` (the repository as ``working_dir``, or the installed
  package); each training runs in its own node-local scratch folder, downloads what it needs,
  uploads its run folder as it trains, and is retried by Ray (``max_retries``) if its node dies,
  resuming from its last uploaded checkpoint.

Either way a training runs inside its Ray task's process: the task calls the trainer's function
(`amot_mj.trainers`) with the settings its job carries, writes the training's output to the
run's log, and reports its progress from a thread beside it. Nothing is started from the
repository's ``scripts/``, so an installed package runs a sweep from any directory.

Evaluations (the search's trial scores, every run's evaluation and validation, the diagnostic
rows) are tasks too, one CPU each; the driver only writes their JSON, the tables and figures.
"""

from __future__ import annotations

from amot_mj.cluster.progress import Board, Status, eta, make_board, status_line
from amot_mj.cluster.run_store import Runs
from amot_mj.cluster.session import (
    EXCLUDES,
    SOURCE,
    check_address,
    ray_session,
    runtime_env,
    set_defaults,
    slots,
)
from amot_mj.cluster.tasks import (
    MAX_RETRIES,
    SUPERSEDED,
    TAIL_LINES,
    USER_ERROR,
    evaluate_all,
    evaluate_task,
    get,
    train_task,
)

__all__ = ["EXCLUDES", "MAX_RETRIES", "SOURCE", "SUPERSEDED", "TAIL_LINES", "USER_ERROR", "Board",
           "Runs", "Status", "check_address", "eta", "evaluate_all", "evaluate_task", "get",
           "make_board", "ray_session", "runtime_env", "set_defaults", "slots", "status_line",
           "train_task"]
