"""Environment steps per second against a floor measured in the same run (``amot-mj bench``).

The floor of an environment is a bare loop over the same MuJoCo model: ``mj_step`` with the same
substeps plus the sensing of the states the env visits (recorded in a first pass that is also the
warm-up): the geometry call (`amot_mj.sim.core.observe_state`) and, for
MultiCameraEnv with a detector (``--detector``, default the preset's ``projection``), the
reconstruction of every target from its detections (`amot_mj.reconstruction.measure`), which the
environment reports each step. ``ratio`` is the env's time per step divided by the floor's (1.0 =
no overhead): the median, with its interquartile range, of ``--repeats`` (7 by default)
interleaved env / floor pairs, with torch pinned to one thread (the result's ``_threads`` also
records the OpenMP and BLAS thread settings of the environment). CoordinatorEnv's step runs ``coordinator_period`` control steps with the scripted
executor, so its floor does too, and counts the executor's own arithmetic (its observation
encoding and action choice). The batched rows (`ExecutorVecEnv`, `VecMultiCamera`: 8 copies
stepped by one `amot_mj.sim.world.World`) are timed per copy-step against a batched floor:
``mj_step`` for every copy, then one batched sensing call on the states the batch visited.

Other modes: ``--train`` (each trainer's throughput, configurations side by side, with its
learning curves), ``--threads`` (the copies' physics serially and over two threads),
``--sensing`` (occluders and the render detector), ``--batched`` (MuJoCo Warp), ``--world``
(one World of E worlds against E single worlds and E single envs, `amot_mj.bench.world`) and
``--eval`` (every method's evaluation under torch's default threads, the package's default and
one thread, `amot_mj.bench.evaluation`). The
benchmark tables of the README and the docs are written from the committed results/bench*.json
by ``scripts/docs_tables.py``.

The modules: `amot_mj.bench.subjects` (the measured envs and the timing loop),
`amot_mj.bench.floors` (the floors), `amot_mj.bench.envs` (the default mode, ``--sensing`` and
``--threads``), `amot_mj.bench.warp` (``--batched``), `amot_mj.bench.train` (``--train``) and
`amot_mj.bench.output` (the tables and the JSON).
"""

from __future__ import annotations

from amot_mj.bench.envs import bench_envs, bench_sensing, bench_threads
from amot_mj.bench.evaluation import bench_eval, show_eval
from amot_mj.bench.output import (
    print_result,
    show_batched,
    show_envs,
    show_sensing,
    show_threads,
    show_train,
    show_world,
)
from amot_mj.bench.train import bench_train
from amot_mj.bench.warp import bench_batched
from amot_mj.bench.world import bench_world

# (argument that picks the mode, measurement, table), the first one set wins; none: the envs
MODES = (("train", bench_train, show_train), ("threads", bench_threads, show_threads),
         ("sensing", bench_sensing, show_sensing), ("batched", bench_batched, show_batched),
         ("world", bench_world, show_world), ("eval", bench_eval, show_eval))


def run(a) -> dict:
    """Measure the mode that the checked arguments pick, print the result (a table, or one JSON
    object with ``a.json``) and return it.

    Args:
        a: The checked arguments (`amot_mj.commands.bench.Args`); the first of ``train``,
            ``threads``, ``sensing``, ``batched``, ``world`` and ``eval`` that is set picks the
            mode, none the environments.

    Returns:
        The mode's result, with ``_threads`` (torch's 1 and the OpenMP and BLAS thread
        variables) added.
    """
    import os

    import torch

    measure, show = next(((m, s) for name, m, s in MODES if getattr(a, name)),
                         (bench_envs, show_envs))
    threads = torch.get_num_threads()
    torch.set_num_threads(1)  # small networks: intra-op threads only oversubscribe the cores
    try:
        res = measure(a)
    finally:
        torch.set_num_threads(threads)
    res["_threads"] = {"torch": 1, **{k: os.environ.get(k) for k in
                                      ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS")}}
    print_result(res, show, a)
    return res
