"""Refusals of values that look like numbers or storages and are not: NaN and inf in any float
option, a storage of a scheme the sweeps do not keep runs in, a '..' in a storage URI."""

from __future__ import annotations

import pytest

from amot_mj.commands import main


@pytest.mark.parametrize("argv, says", [
    (["train-marl", "--lr", "nan"], "--lr: invalid finite number value: 'nan'"),
    (["train-marl", "--gamma", "inf"], "--gamma: invalid finite number value: 'inf'"),
    (["train-executor", "--learning-rate=-inf"], "--learning-rate: invalid finite number"),
    (["sweep", "sweeps/smoke.yaml", "--storage", "/tmp/x", "--upload-every", "nan"],
     "--upload-every: invalid finite number value: 'nan'"),
    (["sweep", "sweeps/smoke.yaml", "--storage", "memory://amot/runs"],
     "memory:// is not a storage the sweeps keep runs in"),
    (["sweep", "sweeps/smoke.yaml", "--storage", "file:///tmp/a/../b"], "has a '..' in its path"),
    (["sweep", "sweeps/smoke.yaml", "--storage", "s3://bucket/../other"], "has a '..'"),
])
def test_refused_with_one_line(argv, says, capsys):
    assert main(argv) == 2
    err = capsys.readouterr().err
    assert says in err and err.count("\n") == 1, err


def test_the_library_refuses_them_too():
    from amot_mj.cluster import Runs
    from amot_mj.errors import UsageError
    from amot_mj.storage import canonical

    with pytest.raises(UsageError, match="finite"):
        Runs.at(storage="/tmp/x", upload_every=float("nan"))
    with pytest.raises(UsageError, match="finite"):
        Runs.at(storage="/tmp/x", upload_every=float("inf"))
    with pytest.raises(UsageError, match="ftp:// is not a storage"):
        canonical("ftp://host/runs")
    assert canonical("s3://bucket/runs/") == "s3://bucket/runs"


@pytest.mark.parametrize("make", ["MultiCameraEnv", "ExecutorEnv", "CoordinatorEnv"])
@pytest.mark.parametrize("bad", [5, None, b"n4m5", ["n4m5"]])
def test_env_constructors_name_a_wrong_config_type(make, bad):
    import amot_mj.envs
    from amot_mj.errors import UsageError

    with pytest.raises(UsageError, match=f"{make}\\(cfg=...\\): cfg must be an amot_mj.Config.*"
                                         f"got {type(bad).__name__}"):
        getattr(amot_mj.envs, make)(bad)


@pytest.mark.parametrize("key, value", [("hidden", 40000), ("n_cameras", 17), ("hidden", True)])
def test_a_marl_policy_description_over_the_limits_is_refused_before_building(key, value,
                                                                             tmp_path):
    """A policy.json claiming 40,000 hidden units is refused from its description, before the
    weights are read or a network is allocated."""
    import json
    import shutil
    import tracemalloc

    from amot_mj.assets import assets_dir
    from amot_mj.envs import MultiCameraEnv
    from amot_mj.policies import make_policy
    from amot_mj.policies.io import PolicyLoadError

    src = assets_dir() / "policies" / "mappo" / "n4m5"
    dst = tmp_path / "mappo"
    shutil.copytree(src, dst)
    desc = next(dst.glob("*.json"))
    meta = json.loads(desc.read_text())
    meta[key] = value
    desc.write_text(json.dumps(meta))
    env = MultiCameraEnv("n4m5")
    tracemalloc.start()
    with pytest.raises(PolicyLoadError, match=key):
        make_policy("mappo", env, path=dst)
    _, peak = tracemalloc.get_traced_memory()
    tracemalloc.stop()
    assert peak < 50 * 2 ** 20  # nothing the size of the claimed network was allocated


@pytest.mark.parametrize("occluders, says", [
    ([{"kind": "box", "x": 20, "y": 20, "hx": 5, "hy": 5, "height": 1e300}], r"height 1e\+300 is over"),
    ([{"kind": "box", "x": 20, "y": 20, "hx": 1, "hy": 1, "height": 3}] * 65, "65 entries"),
    ([{"kind": "box", "x": 50, "y": 5, "hx": 5, "hy": 5, "height": 3}],
     r"covers the mount of camera 0 at \(50, 0\)"),
    ([{"kind": "pillar", "x": 3, "y": 50, "radius": 3, "height": 3}], "covers the mount of camera 3"),
])
def test_occluders_are_bounded_and_never_cover_a_mount(occluders, says):
    from amot_mj.config import load_config
    from amot_mj.errors import ConfigError

    with pytest.raises(ConfigError, match=says):
        load_config("n4m5", occluders=occluders)


@pytest.mark.parametrize("argv, says", [
    (["evaluate", "--methods", "greedy", "--episodes", "1", "--rerun", "/proc/nope"],
     "--rerun: cannot write in /proc"),
    (["render", "--method", "greedy", "--rerun", "/proc/x.rrd"], "--rerun: cannot write in /proc"),
    (["evaluate", "--methods", "greedy", "--episodes", "1", "--out", "/proc/x.json"],
     "--out: cannot write in /proc"),
    (["evaluate", "--methods", "greedy", "--episodes", "1", "--out", "/etc/passwd/x.json"],
     "is a file, not a folder"),
])
def test_an_unwritable_output_is_refused_before_the_work(argv, says, capsys):
    assert main(argv) == 2
    captured = capsys.readouterr()
    assert says in captured.err and captured.err.count("\n") == 1, captured.err
    assert "VDM2C" not in captured.out  # nothing was evaluated first
