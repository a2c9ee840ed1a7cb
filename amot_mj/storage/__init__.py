"""Where a sweep's run folders live when no node shares a filesystem: a storage URI.

`RunStore` opens a local path, ``file://``, or any filesystem pyarrow (``s3://``, ``gs://``,
``hdfs://``) or fsspec knows; paths inside it are POSIX paths relative to its root, in the same
layout as a local ``runs/`` folder (``<sweep>/seed<s>/<run>/...``).

A training works in a node-local scratch folder. `fetch` downloads what it needs first (a partial
run to resume, the executors a coordinator runs over), and `Mirror` uploads its run folder while
it trains: every file as it changes, the newest checkpoint only as a consistent pair
(``progress.csv``, then the checkpoint, then ``latest.json``), and ``summary.json`` last, after
the training ended. So a training that loses its node resumes elsewhere from its last uploaded
checkpoint, and the driver tells done / partial / new from the storage alone.
"""

from amot_mj.storage.store import CHECKPOINTS, SKIP_FOR_EVALUATION, RunStore, canonical, relative
from amot_mj.storage.sync import Mirror, Superseded, fetch, localise_executors, portable_config

__all__ = ["CHECKPOINTS", "SKIP_FOR_EVALUATION", "Mirror", "RunStore", "Superseded", "canonical",
           "fetch", "localise_executors", "portable_config", "relative"]
