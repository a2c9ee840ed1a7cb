"""The run plumbing under every trainer: run folders (`amot_mj.runtime.run_folders`), the progress log
(`amot_mj.runtime.progress`), checkpoints (`checkpoints`) and worker processes with their pipes
(`workers`). It imports no environment, policy or trainer."""

from amot_mj.runtime.checkpoints import checkpoint_errors, save_checkpoint, start_run
from amot_mj.runtime.progress import ProgressLog
from amot_mj.runtime.run_folders import RunExistsError, RunMismatchError, prepare_run, read_latest

__all__ = ["ProgressLog", "RunExistsError", "RunMismatchError", "checkpoint_errors",
           "prepare_run", "read_latest", "save_checkpoint", "start_run"]
