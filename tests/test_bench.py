"""amot-mj bench (scripts/bench.py, amot_mj.bench) runs and reports its ratios (no timing is asserted: the machines are shared)."""

import math
import types

import pytest

from amot_mj.bench import floors, output, subjects, train
from amot_mj.commands import bench


def test_env_table_has_a_ratio_per_environment_and_preset(capsys):
    res = bench.main(["--presets", "n4m5", "--steps", "20", "--repeats", "1", "--json"])
    assert res.pop("_threads")["torch"] == 1  # torch pinned for the measurement
    assert set(res) == {"MultiCameraEnv", "ExecutorEnv(k=2)", "CoordinatorEnv",
                        "ExecutorVecEnv(k=2, 8 copies)", "VecMultiCamera(8 copies)"}
    for rows in res.values():
        r = rows["n4m5"]  # one pair: its ratio is the ratio of the medians
        assert r["ratio"] > 0 and math.isclose(r["ratio"], r["floor_steps_per_s"] / r["steps_per_s"])
        assert r["pairs"] == 1 and r["ratio_iqr"] == [r["ratio"], r["ratio"]]
    res = bench.main(["--presets", "n4m5", "--steps", "5", "--repeats", "7", "--json"])
    r = res["MultiCameraEnv"]["n4m5"]
    assert r["pairs"] == 7 and r["ratio_iqr"][0] <= r["ratio"] <= r["ratio_iqr"][1]


@pytest.mark.slow
def test_sensing_variants_are_measured_against_the_plain_floor():
    res = bench.main(["--sensing", "n4m5", "--steps", "20", "--repeats", "1", "--json"])
    assert res.pop("_threads")["torch"] == 1
    assert list(res) == ["n4m5", "n4m5-occ", "n4m5 detector=render"]
    assert res["n4m5"]["ratio_to_plain_env"] == 1.0
    assert all(r["ratio_to_floor"] > 0 for r in res.values())


def test_batched_floor_senses_the_states_the_batch_visits():
    from amot_mj.config import load_config

    vec, run = subjects.bench_vec_multi(load_config("n4m5-occ"), 12, 1)
    frames = floors.visited_batch_frames(vec.world, run, 12)
    assert len(frames) == 12 and "observe" not in vars(vec.world)
    assert frames[0][0].shape == (8, 4, 3) and not (frames[0][2] == frames[1][2]).all()
    floors.floor_batch_fn(vec.world, frames)(3)  # occluded: each copy's rays


def test_threads_report_both_ways_for_each_environment():
    res = bench.main(["--threads", "--presets", "n4m5", "--steps", "16", "--repeats", "1",
                      "--json"])
    del res["_threads"]
    assert set(res) == {"ExecutorEnv(k=2)", "MultiCameraEnv"}
    for rows in res.values():
        r = rows["n4m5"]
        assert math.isclose(r["speedup"], r["serial_us_per_step"] / r["threads_us_per_step"])


def test_floor_senses_the_states_the_env_visits():
    from amot_mj.config import load_config

    env, run = subjects.bench_multi(load_config("n4m5"), 30, 1)
    frames = floors.visited_frames(env, run, 30)
    assert len(frames) == 30 and "step" not in vars(env.sim)  # the recording hook is gone
    moved = sum(not (a[2] == b[2]).all() for a, b in zip(frames, frames[1:], strict=False))
    assert moved == 29  # the targets walk: every recorded state differs from the one before


@pytest.mark.slow
def test_train_breakdown_reports_every_trainer_in_every_configuration(tmp_path):
    res = bench.main(["--train", "--train-scale", "0.05", "--json", "--curves", str(tmp_path),
                      "--train-episode-steps", "40"])
    del res["_threads"]
    assert list(res) == ["executor PPO (k=2)", "coordinator PPO", "MAPPO", "MADDPG"]
    assert (tmp_path / "curves.png").stat().st_size > 0
    for rows in res.values():
        assert list(rows) == ["one by one", "batch", "2 workers"]
        assert rows["one by one"]["speedup"] == 1.0
        for r in rows.values():
            # the batch and the workers compute what one-by-one stepping does: the same curve
            assert r["same_curve"] is True and r["episodes"] > 0
            shares = [r["env_share"], r["inference_share"], r["updates_share"]]
            assert r["steps_per_s"] > 0 and all(0.0 <= x <= 1.0 for x in shares)
            assert sum(shares) <= 1.0 + 1e-9


def test_timers_count_an_inherited_method_once_and_leave_no_trace():
    class Base:
        def step(self):
            return 1

    class Child(Base):
        pass

    tm = train._Timers()
    tm.wrap(Base, "step", "env")
    assert Child().step() == 1 and "env" in tm.s
    tm.restore()
    assert "step" not in vars(Child) and Base.step(Child()) == 1
    tm.wrap(Child, "step", "child")  # inherited: deleted again on restore, not copied down
    tm.restore()
    assert "step" not in vars(Child)


def test_tables_keep_their_columns(capsys):
    res = {"MultiCameraEnv": {"n4m5": {"steps_per_s": 1234.4, "floor_steps_per_s": 2345.6,
                                       "ratio": 1.9, "ratio_iqr": [1.85, 1.96]}},
           "_threads": {"torch": 1}}
    output.print_result(res, output.show_envs, types.SimpleNamespace(json=False))
    assert capsys.readouterr().out.splitlines() == [
        "environment                    preset    env steps/s  floor steps/s  ratio IQR         ",
        "MultiCameraEnv                 n4m5             1234           2346   1.90 1.85-1.96   "]
    rows = {"native_steps_per_s": 10.0, "2": {"world_steps_per_s": 18.0, "ratio_to_native": 0.9},
            "mappo": {"native_steps_per_s": 8.0,
                      "2": {"train_steps_per_s": 4.0, "ratio_to_native": 0.5}}}
    output.show_batched({"n4m5": rows}, types.SimpleNamespace(num_worlds=[2]))
    assert capsys.readouterr().out.splitlines() == [
        "preset  worlds  world steps/s  native steps/s   ratio",
        "n4m5         2             18              10    0.90",
        "n4m5         2 MAPPO training steps/s 4 (native MAPPO 8, ratio 0.50)"]


def test_world_bench_times_one_world_against_single_worlds_and_envs(capsys):
    res = bench.main(["--world", "--world-sizes", "3", "--presets", "n4m5", "--steps", "6",
                      "--repeats", "3"])
    r = res["World(3 worlds)"]["n4m5"]
    assert r["pairs"] == 3 and r["speedup_iqr"][0] <= r["speedup"] <= r["speedup_iqr"][1]
    assert min(r["world_steps_per_s"], r["single_worlds_steps_per_s"],
               r["single_envs_steps_per_s"]) > 0
    assert "World(3 worlds)" in capsys.readouterr().out  # the table, without the settings


def test_the_cases_bar_shows_at_a_terminal_only_and_not_with_no_progress(monkeypatch, capsys):
    import io
    import sys
    import types

    from amot_mj.bench.subjects import cases
    from amot_mj.cli import parse
    from amot_mj.commands.bench import Args

    assert parse(Args, []).progress and not parse(Args, ["--no-progress"]).progress
    on, off = types.SimpleNamespace(progress=True), types.SimpleNamespace(progress=False)
    bar = cases(["n4m5", "n6m6"], off, "envs")
    assert bar.disable and list(bar) == ["n4m5", "n6m6"]
    assert cases(["n4m5"], on, "envs").disable  # stderr is no terminal under pytest
    assert capsys.readouterr().err == ""

    class Terminal(io.StringIO):
        def isatty(self):
            return True

    term = Terminal()
    monkeypatch.setattr(sys, "stderr", term)
    bar = cases(["n4m5", "n6m6"], on, "envs")
    assert not bar.disable and list(bar) == ["n4m5", "n6m6"]
    assert "bench envs" in term.getvalue()
