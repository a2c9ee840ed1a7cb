"""Every seed stream of the project, named, in ranges that are disjoint by construction.

=================  =====================================  =========================================
stream             seeds                                  used by
=================  =====================================  =========================================
test3              6,000,000 .. 6,999,999                 protocol 3: the generalists' frozen sweep's
                                                          one final evaluation (every layout)
layout_mounts      5,000,000 .. 5,000,999                 the held-out layouts' random mounts (no
                                                          episode seed)
test2              4,000,000 .. 4,999,999                 protocol 2: the frozen sweep's one final
                                                          evaluation
selection          3,000,000 .. 3,999,999                 protocol 2: choosing search trials and the
                                                          training seed to ship
test               2,000,000 .. 2,999,999                 protocol 1 (Table I v1): the frozen
                                                          sweep's one final evaluation
evaluation         1,000,000 .. 1,999,999                 development evaluation, ``scripts/table.py``
validation         900,000 .. 999,999                     checkpoint choice (protocol 1: every
                                                          choice: checkpoints, search, seeds)
training           ``TRAIN_BASE`` + (stream, seed) block   every training episode (below)
=================  =====================================  =========================================

A training run is identified by its stream (``executor_k1`` .. ``executor_k10``,
``coordinator``, ``mappo``, ``maddpg``) and its training seed ``s`` in ``0 .. MAX_TRAIN_SEED``.
It owns the block ``TRAIN_BASE + (stream_id * 2^16 + s) * 2^40`` of ``2^40`` seeds, and its
episode or environment-copy ``i`` uses seed ``block + i``. Blocks of different runs never
overlap, and every block lies above 2^60, far above the validation, evaluation and test ranges,
so no training seed and no budget the scripts accept (``MAX_TRAIN_INDEX`` episodes per run) can
reach them. Nothing is ever chosen on evaluation or test seeds. A test split is read once per
frozen sweep protocol (`amot_mj.report`, which writes the sweep file's sha256, the code's tree
hash and the commit first); the evaluation split is the one development looked at. `RANGES`
lists every named range; `test_seeds.py` checks them and the training blocks pairwise
disjoint.
"""

from __future__ import annotations

from dataclasses import dataclass

from amot_mj.errors import UsageError


@dataclass(frozen=True)
class SeedRange:
    """A named, disjoint block of episode seeds: ``start .. start + size - 1``."""
    name: str
    start: int
    size: int

    @property
    def stop(self) -> int:
        """One past the last seed of the range."""
        return self.start + self.size

    def check(self, first: int, count: int = 1) -> range:
        """The seeds ``first .. first + count - 1``, or UsageError if they leave this range.

        Args:
            first: The first seed, an int.
            count: The number of seeds, an int of at least 1.

        Returns:
            ``range(first, first + count)``.

        Raises:
            UsageError: ``first`` or ``count`` is not an int (or ``count`` is below 1), or the seeds
                leave this range.
        """
        if isinstance(first, bool) or not isinstance(first, int):
            raise UsageError(f"{self.name} seed {first!r} must be an integer")
        if isinstance(count, bool) or not isinstance(count, int) or count < 1:
            raise UsageError(f"number of {self.name} episodes {count!r} must be an integer >= 1")
        if not (self.start <= first and first + count <= self.stop):
            raise UsageError(f"{self.name} seeds {first}..{first + count - 1} leave the "
                             f"{self.name} range {self.start}..{self.stop - 1}; pick a first seed "
                             f"and a count inside it")
        return range(first, first + count)


VALIDATION = SeedRange("validation", 900_000, 100_000)
EVALUATION = SeedRange("evaluation", 1_000_000, 1_000_000)
TEST = SeedRange("test", 2_000_000, 1_000_000)
SELECTION = SeedRange("selection", 3_000_000, 1_000_000)
TEST2 = SeedRange("test2", 4_000_000, 1_000_000)
# the random mounts of the held-out layouts (`amot_mj.layouts.held_out_layouts`); no episode seed
LAYOUT_MOUNTS = SeedRange("layout_mounts", 5_000_000, 1_000)
TEST3 = SeedRange("test3", 6_000_000, 1_000_000)  # protocol 3: presets and held-out layouts alike
RANGES = (VALIDATION, EVALUATION, TEST, SELECTION, TEST2, LAYOUT_MOUNTS, TEST3)  # every range
SPLITS = {r.name: r for r in RANGES if r is not LAYOUT_MOUNTS}  # the episodes' splits
TEST_SPLITS = ("test", "test2", "test3")  # read once each, after a freeze (`amot_mj.report`)
VAL_SEED_START = VALIDATION.start
EVAL_SEED_START = EVALUATION.start

MAX_EXECUTOR_K = 10  # executors train for k = 1..MAX_EXECUTOR_K targets (m <= 10 in training)
# every training run's stream; a stream's index fixes its seed block, so new streams go at the
# end (executor_k9 and executor_k10 came after the others) and no existing block ever moves
STREAMS = (tuple(f"executor_k{k}" for k in range(1, 9)) + ("coordinator", "mappo", "maddpg")
           + tuple(f"executor_k{k}" for k in range(9, MAX_EXECUTOR_K + 1)))
MAX_TRAIN_SEED = 2 ** 16 - 1
MAX_TRAIN_INDEX = 2 ** 40 - 1
TRAIN_BASE = 2 ** 60


def split_seeds(split: str, first: int | None, count: int) -> range:
    """The seeds of ``count`` episodes of ``split`` from ``first``; UsageError when they leave the
    range.

    Args:
        split: A name of `SPLITS`: 'evaluation', 'validation', 'selection', 'test', 'test2' or
            'test3'.
        first: The first episode's seed; None: the start of the split's range.
        count: The number of episodes, at least 1.

    Returns:
        The seeds, as `SeedRange.check` returns them.

    Raises:
        UsageError: An unknown split, or seeds outside its range.
    """
    if split not in SPLITS:
        raise UsageError(f"split {split!r} is not one of {sorted(SPLITS)}")
    r = SPLITS[split]
    return r.check(r.start if first is None else first, count)


def check_train_seed(seed) -> int:
    """``seed`` when it is a valid training seed (an int in 0..`MAX_TRAIN_SEED`); UsageError
    otherwise.

    Args:
        seed: The training seed to check (a bool is refused).

    Returns:
        ``seed``, unchanged.

    Raises:
        UsageError: ``seed`` is not an int in 0..`MAX_TRAIN_SEED`.
    """
    if isinstance(seed, bool) or not isinstance(seed, int) or not 0 <= seed <= MAX_TRAIN_SEED:
        raise UsageError(f"training seed {seed!r} must be an integer in 0..{MAX_TRAIN_SEED}")
    return seed


def training_block(stream: str, seed: int) -> int:
    """The first seed of the block of training run (stream, seed).

    Args:
        stream: A name of `STREAMS` (``executor_k1`` .. ``executor_k10``, ``coordinator``,
            ``mappo``, ``maddpg``).
        seed: The run's training seed, 0..`MAX_TRAIN_SEED`.

    Returns:
        ``TRAIN_BASE + (stream_id * 2^16 + seed) * 2^40``, stream_id the index of ``stream`` in
            `STREAMS`.

    Raises:
        UsageError: An unknown stream or a bad training seed.
    """
    if stream not in STREAMS:
        raise UsageError(f"unknown seed stream {stream!r}; known: {STREAMS}")
    check_train_seed(seed)
    return TRAIN_BASE + ((STREAMS.index(stream) << 16) + seed) * 2 ** 40


def training_seed(stream: str, seed: int, index: int) -> int:
    """Seed of episode (or environment copy) ``index`` of training run (stream, seed).

    Args:
        stream: A name of `STREAMS`.
        seed: The run's training seed, 0..`MAX_TRAIN_SEED`.
        index: The episode or environment copy, 0..`MAX_TRAIN_INDEX`.

    Returns:
        ``training_block(stream, seed) + index``.

    Raises:
        UsageError: An unknown stream, a bad training seed, or ``index`` out of range.
    """
    if isinstance(index, bool) or not isinstance(index, int) or not 0 <= index <= MAX_TRAIN_INDEX:
        raise UsageError(f"training episode index {index!r} is outside 0..{MAX_TRAIN_INDEX}: the "
                         "run's budget is too large for its seed block")
    return training_block(stream, seed) + index


def executor_stream(k: int) -> str:
    """The seed stream name of the executor trained for ``k`` targets (``"executor_k<k>"``).

    Args:
        k: The number of targets the executor is trained for (1..`MAX_EXECUTOR_K` names a
            stream of `STREAMS`; not checked).

    Returns:
        ``"executor_k<k>"``.
    """
    return f"executor_k{k}"


def stream_of(seed: int) -> str:
    """Which named stream a seed belongs to.

    Args:
        seed: An episode seed, an int.

    Returns:
        The name of its range in `RANGES` (a split of `SPLITS`), its training stream of
            `STREAMS`, or 'other' for seeds no part of amot_mj hands out.
    """
    for r in RANGES:
        if r.start <= seed < r.stop:
            return r.name
    if seed >= TRAIN_BASE:
        block = (seed - TRAIN_BASE) >> 40
        sid = block >> 16
        if sid < len(STREAMS):
            return STREAMS[sid]
    return "other"
