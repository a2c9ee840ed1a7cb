"""The run plumbing under every trainer: run folders (`amot_mj.train.runs`), the progress log
(`amot_mj.train.progress`), checkpoints (`checkpoints`) and worker processes with their pipes
(`workers`). It imports no environment, policy or trainer."""

from amot_mj.runtime.checkpoints import checkpoint_errors, save_checkpoint, start_run
from amot_mj.train.progress import ProgressLog
from amot_mj.train.runs import RunExistsError, RunMismatchError, prepare_run, read_latest

__all__ = ["ProgressLog", "RunExistsError", "RunMismatchError", "checkpoint_errors",
           "prepare_run", "read_latest", "save_checkpoint", "start_run"]
