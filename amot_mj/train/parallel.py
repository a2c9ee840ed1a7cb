"""SB3's sharded vectorised env and the worker-pipe helpers live in `amot_mj.runtime.workers`
(the run plumbing under every trainer); this name stays for existing imports."""

from amot_mj.runtime.workers import (
    ShardedVecEnv,
    WorkerError,
    make_vec_env,
    recv,
    send_failure,
    shards,
)

__all__ = ["ShardedVecEnv", "WorkerError", "make_vec_env", "recv", "send_failure", "shards"]
