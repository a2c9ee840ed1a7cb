"""Seed streams: named, disjoint by construction, and actually used by every trainer."""

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from amot_mj import seeds
from amot_mj.cli import MAX_ENVS, MAX_TOTAL_STEPS
from amot_mj.config import load_config
from amot_mj.errors import UsageError
from amot_mj.evaluate import evaluate
from amot_mj.marl.team_envs import VecMultiCamera


def test_named_ranges_do_not_overlap():
    assert seeds.VALIDATION.stop <= seeds.EVALUATION.start
    lowest_training = seeds.training_seed(seeds.STREAMS[0], 0, 0)
    assert lowest_training >= max(seeds.VALIDATION.stop, seeds.EVALUATION.stop)
    # what the scripts accept (steps x copies) fits in one run's block
    assert MAX_TOTAL_STEPS * MAX_ENVS <= seeds.MAX_TRAIN_INDEX


def _blocks() -> dict:
    """Every named seed range and every training run's block, as integer ranges."""
    out = {r.name: range(r.start, r.stop) for r in seeds.RANGES}
    for stream in seeds.STREAMS:
        for s in (0, 1, seeds.MAX_TRAIN_SEED):
            b = seeds.training_block(stream, s)
            out[f"{stream}/seed{s}"] = range(b, b + seeds.MAX_TRAIN_INDEX + 1)
    return out


def test_every_stream_and_split_is_pairwise_disjoint():
    """Selection, validation, evaluation and the three test splits, and the training blocks
    (lowest, second and highest training seed of every stream), overlap nowhere."""
    blocks = _blocks()
    for name in ("selection", "validation", "evaluation", "test", "test2", "test3"):
        assert name in blocks and blocks[name] == range(
            seeds.SPLITS[name].start, seeds.SPLITS[name].stop)
        assert len(blocks[name]) >= 100_000
    items = sorted(blocks.items(), key=lambda kv: kv[1].start)
    for (na, a), (nb, b) in zip(items, items[1:], strict=False):  # sorted: neighbours suffice
        assert a.stop <= b.start, f"{na} {a} overlaps {nb} {b}"
    for na, a in blocks.items():  # and every pair, the direct way
        for nb, b in blocks.items():
            if na < nb:
                assert max(a.start, b.start) >= min(a.stop, b.stop), (na, nb)
    for name in ("selection", "validation", "evaluation", "test", "test2", "test3"):
        r = seeds.SPLITS[name]
        assert {seeds.stream_of(r.start), seeds.stream_of(r.stop - 1)} == {name}
        assert seeds.split_seeds(name, None, 30) == range(r.start, r.start + 30)


run_ids = st.tuples(st.sampled_from(seeds.STREAMS), st.integers(0, seeds.MAX_TRAIN_SEED),
                    st.integers(0, seeds.MAX_TRAIN_INDEX))


@settings(max_examples=300, deadline=None)
@given(run_ids, run_ids)
def test_training_seeds_are_disjoint_by_construction(a, b):
    sa, sb = seeds.training_seed(*a), seeds.training_seed(*b)
    assert (sa == sb) == (a == b)
    assert seeds.stream_of(sa) == a[0]
    assert seeds.stream_of(sa) not in ("evaluation", "validation")


@pytest.mark.parametrize("call", [lambda: seeds.training_seed("mappo", -1, 0),
                                  lambda: seeds.training_seed("mappo", seeds.MAX_TRAIN_SEED + 1, 0),
                                  lambda: seeds.training_seed("mappo", 0, seeds.MAX_TRAIN_INDEX + 1),
                                  lambda: seeds.training_seed("ppo", 0, 0),
                                  lambda: seeds.EVALUATION.check(999_999, 5),
                                  lambda: seeds.EVALUATION.check(1_999_999, 2),
                                  lambda: seeds.VALIDATION.check(900_000, 0)])
def test_out_of_range_is_refused(call):
    with pytest.raises(UsageError):
        call()


def test_evaluate_refuses_non_evaluation_seeds():
    with pytest.raises(UsageError, match="evaluation range"):
        evaluate(load_config("n4m5", episode_steps=5), "greedy", episodes=2, seed=5,
                 progress=False)


@pytest.mark.parametrize("train_seed", [0, 1, 7])
def test_marl_training_episodes_never_use_evaluation_or_validation_seeds(train_seed, monkeypatch):
    # the old rule seed * 1_000_003 + episode put --seed 1 on the evaluation seeds
    used = []
    from amot_mj.envs.multi_camera import MultiCameraEnv

    orig = MultiCameraEnv.reset

    def spy(self, seed=None, options=None):
        used.append(seed)
        return orig(self, seed=seed, options=options)

    monkeypatch.setattr(MultiCameraEnv, "reset", spy)
    vec = VecMultiCamera(load_config("n4m5", episode_steps=3), n_envs=2, seed=train_seed,
                         stream="mappo")
    vec.reset()
    for _ in range(7):
        vec.step(np.full((2, 4), 4))
    assert len(used) == 2 + 2 * 2 and len(set(used)) == len(used)
    assert all(seeds.stream_of(s) == "mappo" for s in used), used
    other = VecMultiCamera(load_config("n4m5"), 1, train_seed, stream="maddpg")
    assert other._next_seed() not in used


def test_sb3_training_copies_reset_from_their_stream(tmp_path, monkeypatch):
    from amot_mj.envs.executor import ExecutorEnv
    from amot_mj.train.phases import train_executor

    used = []
    orig = ExecutorEnv.reset

    def spy(self, *, seed=None, options=None):
        used.append(seed)
        return orig(self, seed=seed, options=options)

    monkeypatch.setattr(ExecutorEnv, "reset", spy)
    train_executor(load_config("n4m5", episode_steps=20), 2, tmp_path / "k2", total_steps=128,
                   n_envs=2, seed=3, hyper={"net_arch": [8], "n_steps": 64, "batch_size": 64},
                   eval_episodes=1, progress=False, eval_every=10**6, checkpoint_every=10**6)
    explicit = [s for s in used if s is not None]
    assert explicit, "the training copies were never seeded"
    names = {seeds.stream_of(s) for s in explicit}
    # training copies come from executor_k2's block; validation episodes from validation
    assert names <= {"executor_k2", "validation"} and "executor_k2" in names, names


def test_new_streams_came_at_the_end_so_no_earlier_run_changes_its_seeds():
    """A stream's index fixes its seed block: the executors for 9 and 10 targets were added
    after the eleven streams every earlier run used, whose blocks stay where they were."""
    before = tuple(f"executor_k{k}" for k in range(1, 9)) + ("coordinator", "mappo", "maddpg")
    assert seeds.STREAMS[:len(before)] == before
    assert seeds.STREAMS[len(before):] == ("executor_k9", "executor_k10")
    assert seeds.training_block("coordinator", 0) == seeds.TRAIN_BASE + (8 << 16) * 2 ** 40
    assert seeds.training_block("executor_k10", 3) == \
        seeds.TRAIN_BASE + ((12 << 16) + 3) * 2 ** 40
    assert seeds.executor_stream(seeds.MAX_EXECUTOR_K) in seeds.STREAMS


def test_executors_train_and_load_for_up_to_ten_targets(tmp_path):
    from amot_mj.commands import main
    from amot_mj.runtime.run_folders import executor_stems
    from amot_mj.train.settings import ExecutorSettings

    ExecutorSettings(k=[seeds.MAX_EXECUTOR_K]).check()
    with pytest.raises(UsageError, match="--k 11 is out of range"):
        ExecutorSettings(k=[seeds.MAX_EXECUTOR_K + 1]).check()
    assert main(["train-executor", "--k", "10", "--targets", "coverable", "--total-steps", "64",
                 "--n-envs", "2", "--eval-episodes", "1", "--eval-every", "64",
                 "--checkpoint-every", "64", "--runs-dir", str(tmp_path), "--no-progress"]) == 0
    assert list(executor_stems(tmp_path / "executors")) == [10]
