"""The sweep file is checked in full before Ray starts, and the sweep command refuses bad
arguments in one line; the storage layer uploads a run as a consistent checkpoint pair."""

import json
import re
import subprocess
import sys
import time
from pathlib import Path

import pytest

from amot_mj.cluster import Runs, check_address, status_line
from amot_mj.errors import ConfigError, UsageError
from amot_mj.paths import check_plain_name, is_plain_name
from amot_mj.storage import Mirror, RunStore, canonical, fetch
from amot_mj.sweep import Job, load_sweep

ROOT = Path(__file__).resolve().parents[1]
SMOKE = ROOT / "sweeps" / "smoke.yaml"


def edited(tmp_path, old, new):
    text = SMOKE.read_text()
    assert re.search(old, text), old
    f = tmp_path / "s.yaml"
    f.write_text(re.sub(old, new, text, count=1))
    return f


@pytest.mark.parametrize("old,new,field", [
    (r"name: smoke", "name: ../ESCAPED", "name"),
    (r"name: smoke", "name: a/b", "name"),
    (r"name: smoke", "name: '..'", "name"),
    (r"name: smoke", "name: smoke\nruns_dir: /", "runs_dir is not read"),
    (r"seeds: \[0, 1\]", "seeds: [0, -1]", r"seeds\[1\]"),
    (r"seeds: \[0, 1\]", "seeds: [0, 99999999999]", r"seeds\[1\]"),
    (r"seeds: \[0, 1\]", "seeds: [0, '1']", r"seeds\[1\]"),
    (r"seeds: \[0, 1\]", "seeds: [1, 1]", "seeds"),
    (r"seeds: \[0, 1\]", "seeds: []", "seeds"),
    (r"presets: \[n4m5, n6m5\]", "presets: []", "presets"),
    (r"presets: \[n4m5, n6m5\]", "presets: [n4m5, n4m5]", "presets"),
    (r"presets: \[n4m5, n6m5\]", "presets: [n4m5, ../x]", "preset"),
    (r"k: \[1, 2\]", "k: [0]", r"executors.k\[0\]"),
    (r"k: \[1, 2\]", "k: [99]", r"executors.k\[0\]"),
    (r"total_steps: 128", "total_steps: 0", "executors.total_steps"),
    (r"total_steps: 64 ", "total_steps: -5 ", "methods.hrl.total_steps"),
    (r"total_steps: 64 ", "total_steps: lots ", "methods.hrl.total_steps"),
    (r"evaluate: \{episodes: 2,", "evaluate: {episodes: 2, budget: 3,", "evaluate"),
    (r"evaluate: \{episodes: 2,", "evaluate: {episodes: 0,", "evaluate.episodes"),
    (r"args: \{n_envs: 2, hidden: 8, checkpoint_every: 200\}",
     "args: {n_envs: 0, hidden: 8, checkpoint_every: 200}", "methods.mappo.args.n_envs"),
    (r"args: \{n_envs: 2, hidden: 8, checkpoint_every: 200\}",
     "args: {n_envs: 2, run_name: ../x}", "methods.mappo.args.run_name"),
    (r"args: \{n_envs: 2, hidden: 8, checkpoint_every: 200\}",
     "args: {n_envs: 2, runs_dir: /tmp}", "methods.mappo.args.runs_dir"),
    (r"args: \{n_envs: 2, hidden: 8, checkpoint_every: 200\}",
     "args: {n_envs: 2, stop_after: 3}", "methods.mappo.args.stop_after"),
    (r"args: \{n_envs: 2, hidden: 8, checkpoint_every: 200\}",
     "args: {n_envs: 2, no_such_option: 3}", "methods.mappo.args.no_such_option"),
    (r"args: \{n_envs: 2, hidden: 8, checkpoint_every: 200\}",
     "args: {n_envs: 2, backend: --resume}", "methods.mappo.args.backend"),
    (r"args: \{n_envs: 2, hidden: 8, checkpoint_every: 200\}",
     "args: {n_envs: 2, hidden: [8, --seed]}", "methods.mappo.args.hidden"),
    (r"net_arch: \[8\]", "net_arch: [8, '--k']", "executors.args.net_arch"),
    (r"targets: coverable\}", "targets: coverable, n_envs: 2}", "given twice"),
    (r"args: \{n_envs: 2, hidden: 8, checkpoint_every: 200\}",
     "args: {n_envs: 2, set: ['beta=.nan']}", "methods.mappo.args.set: config field beta"),
    (r"args: \{n_envs: 2, hidden: 8, checkpoint_every: 200\}",
     "args: {n_envs: 2, set: ['bogus=1']}", "unknown config field"),
    (r"net_arch: \[8\]", "net_arch: [100000, 8]", "executors.args.net_arch"),
    (r"args: \{n_envs: 2, hidden: 8, checkpoint_every: 200\}",
     "args: {n_envs: 2, gamma: 7}", "methods.mappo.args.gamma = 7 must be a number in"),
    (r"args: \{n_envs: 2, hidden: 8, checkpoint_every: 200\}",
     "args: {n_envs: 2, lr: 0.0}", "methods.mappo.args.lr = 0.0 must be a number in"),
    (r"\[log, 1.0e-4, 3.0e-3\], gamma", "[log, 1.0e-4, .inf], gamma", "search range hrl.learning_rate"),
    (r"hidden: \[choice, 8, 16\]\}\n    mappo", "hidden: [choice, -5, abc]}\n    mappo",
     "hidden = -5 must be an integer"),
    (r"args: \{n_envs: 2, hidden: 8, checkpoint_every: 200\}",
     "args: {n_envs: 2, set: [episode_steps]}", "methods.mappo.args.set"),
    (r"methods:\n(.|\n)*?validation", "methods: {}\nvalidation", "methods"),
    (r"search:", "search:\n  seed: -3", "search.seed"),
    (r"val_episodes: 1\n  space", "val_episodes: 0\n  space", "search.val_episodes"),
    (r"hidden: \[choice, 8, 16\]\}\n    mappo",
     "run_name: [choice, a, b]}\n    mappo", "search.space.hrl.run_name"),
])
def test_sweep_file_refusals_name_the_field(tmp_path, old, new, field):
    with pytest.raises(ConfigError, match=field) as err:
        load_sweep(edited(tmp_path, old, new))
    assert "\n" not in str(err.value)


def test_sweep_file_that_is_a_directory_or_empty(tmp_path):
    with pytest.raises(ConfigError, match="directory"):
        load_sweep(tmp_path)
    (tmp_path / "e.yaml").write_text("")
    with pytest.raises(ConfigError, match="mapping"):
        load_sweep(tmp_path / "e.yaml")


def test_a_sweep_passes_set_pairs_to_its_trainings(tmp_path):
    spec = load_sweep(edited(tmp_path, r"args: \{n_envs: 2, hidden: 8, checkpoint_every: 200\}",
                             "args: {n_envs: 2, set: [episode_steps=100, 'beta=1e-3']}"))
    assert spec.methods["mappo"].args["set"] == ["episode_steps=100", "beta=1e-3"]


def test_the_shipped_sweep_files_pass_the_schema():
    for name in ("smoke", "smoke_confirm", "table1", "table1_v2", "occluders"):
        assert load_sweep(ROOT / "sweeps" / f"{name}.yaml").name == name


def test_plain_names():
    for ok in ("smoke", "n4m5-occ", "a.b_c", "..x"):
        assert is_plain_name(ok), ok
    for bad in (".", "..", "a/b", "", "a b", "../x", None, 3):
        assert not is_plain_name(bad), bad
        with pytest.raises(ConfigError):
            check_plain_name(bad, "run name")


def sweep_cli(*args, cwd=ROOT, timeout=120):
    return subprocess.run([sys.executable, "-m", "amot_mj.commands", "sweep", *map(str, args)],
                          capture_output=True, text=True, cwd=cwd, timeout=timeout)


@pytest.mark.parametrize("args,fragment", [
    (["--max-parallel", "0"], "--max-parallel"),
    (["--max-parallel", "-1"], "--max-parallel"),
    (["--runs", "r", "--storage", "s"], "not both"),
    (["--scratch", "s"], "--storage"),
    (["--storage", "s", "--upload-every", "0"], "--upload-every"),
])
def test_sweep_command_refusals(args, fragment):
    out = sweep_cli(SMOKE, *args, "--no-report")
    assert out.returncode == 2, out.stderr
    line = out.stderr.strip()
    assert fragment in line and len(line.splitlines()) == 1, line


def test_unreachable_address_is_one_quick_line():
    t0 = time.perf_counter()
    out = sweep_cli(SMOKE, "--address", "127.0.0.1:1", "--no-report")
    print(f"unreachable --address refused in {time.perf_counter() - t0:.1f} s")
    assert out.returncode == 2
    assert "no Ray cluster answers" in out.stderr and len(out.stderr.strip().splitlines()) == 1
    with pytest.raises(UsageError, match="host:port"):
        check_address("nonsense")


def test_relative_locations_resolve_against_the_callers_directory(tmp_path):
    runs = Runs.at(runs="r", cwd=tmp_path)
    assert runs.local == (tmp_path / "r").resolve() and runs.direct
    store = Runs.at(storage="s", scratch="sc", cwd=tmp_path)
    assert store.storage == f"file://{tmp_path}/s" and store.scratch == str(tmp_path / "sc")
    assert canonical("s3://bucket/runs/") == "s3://bucket/runs"
    with pytest.raises(UsageError, match="'..'"):  # refused, not normalised without a word
        canonical(f"file://{tmp_path}/x/../y")
    with pytest.raises(UsageError, match="absolute"):
        canonical("file://relative/x")


def _checkpoint(run: Path, steps: int) -> None:
    (run / "checkpoints").mkdir(parents=True, exist_ok=True)
    (run / "checkpoints" / "latest.zip").write_bytes(b"z" * steps)
    (run / "checkpoints" / "latest.json").write_text(json.dumps({"num_timesteps": steps,
                                                                 "wall_s": 1.0}))


def test_mirror_uploads_consistent_pairs_and_summary_last(tmp_path):
    store = RunStore(tmp_path / "store")
    run = tmp_path / "scratch" / "sw" / "seed0" / "coordinator_n4m5"
    run.mkdir(parents=True)
    (run / "config.json").write_text(json.dumps({"kind": "coordinator",
                                                 "executors": "/scratch/elsewhere/executors"}))
    (run / "progress.csv").write_text("env_steps,wall_s\n40,1\n")
    _checkpoint(run, 40)
    (run / ".latest.123.tmp.zip").write_bytes(b"half")  # an atomic write in flight
    m = Mirror(store, run, "sw/seed0/coordinator_n4m5", "sw/seed0/executors")
    m.tick()
    rel = "sw/seed0/coordinator_n4m5"
    assert store.read_bytes(f"{rel}/checkpoints/latest.zip") == b"z" * 40
    assert store.read_bytes(f"{rel}/progress.csv").endswith(b"40,1\n")
    assert json.loads(store.read_bytes(f"{rel}/config.json"))["executors"] == "../executors"
    assert not any(".tmp" in f for f in store.files())
    # the trainer wrote the next checkpoint's data but not yet its record: not sent
    time.sleep(0.01)
    (run / "checkpoints" / "latest.zip").write_bytes(b"y" * 80)
    m.tick()
    assert store.read_bytes(f"{rel}/checkpoints/latest.zip") == b"z" * 40
    time.sleep(0.01)
    (run / "progress.csv").write_text("env_steps,wall_s\n40,1\n80,2\n")
    (run / "checkpoints" / "latest.json").write_text('{"num_timesteps": 80, "wall_s": 2.0}')
    m.tick()
    assert store.read_bytes(f"{rel}/checkpoints/latest.zip") == b"y" * 80
    assert store.read_bytes(f"{rel}/progress.csv").endswith(b"80,2\n")
    assert not store.is_file(f"{rel}/summary.json")
    (run / "summary.json").write_text('{"num_timesteps": 80}')
    m.final()
    assert store.is_file(f"{rel}/summary.json")
    stamp = (tmp_path / "store" / rel / "checkpoints" / "latest.zip").stat().st_mtime_ns
    m.final()  # nothing changed: nothing rewritten
    assert (tmp_path / "store" / rel / "checkpoints" / "latest.zip").stat().st_mtime_ns == stamp
    # a download elsewhere resumes with the executors beside it
    (tmp_path / "store" / "sw" / "seed0" / "executors" / "k1").mkdir(parents=True)
    (tmp_path / "store" / "sw" / "seed0" / "executors" / "k1" / "summary.json").write_text("{}")
    other = tmp_path / "node2"
    local = fetch(store, other, rel, ["sw/seed0/executors"], executors_rel="sw/seed0/executors")
    assert (other / "sw/seed0/executors/k1/summary.json").is_file()
    assert json.loads((local / "config.json").read_text())["executors"] == \
        str((other / "sw/seed0/executors").resolve())
    assert (local / "checkpoints" / "latest.zip").read_bytes() == b"y" * 80


def test_status_line_counts_and_eta():
    from amot_mj.train.settings import MARLSettings

    job = Job("seed0/mappo_n4m5", "marl", MARLSettings(), Path("x"), 1000)
    queued = [Job("seed1/mappo_n4m5", "marl", MARLSettings(), Path("y"), 1000)]
    line = status_line(3, {job.key: (job, {"steps": 500, "rate": 50.0})}, queued,
                       {"marl:mappo": 100.0}, 2)
    # 500 left at 50/s (10 s) + 1000 at the recorded 100/s (10 s), over 2 cores: 10 s
    assert line == ("trainings 3 done, 1 running, 1 queued | seed0/mappo_n4m5 500/1000 50/s "
                    "| ETA 0m10s")
    assert status_line(0, {}, queued, {}, 2).endswith("ETA ?")
    # before any of its kind has finished, a queued training goes at its running kin's rate:
    # 500 left at 50/s + 1000 at 50/s, over 2 cores
    assert status_line(0, {job.key: (job, {"steps": 500, "rate": 50.0})}, queued, {},
                       2).endswith("ETA 0m15s")


def test_jobs_are_submitted_longest_expected_first_by_their_kind():
    """MADDPG and MAPPO share a trainer but not a speed: rates are per kind, and the ready jobs
    go to Ray longest expected first, a kind with no recorded rate before all, ties in plan
    order."""
    from amot_mj.sweep.runner import longest_first
    from amot_mj.train.settings import CoordinatorSettings, MARLSettings

    def job(key, trainer, settings, steps):
        return Job(key, trainer, settings, Path(key), steps)

    mappo = job("s0/mappo", "marl", MARLSettings(algo="mappo"), 1000)
    maddpg = job("s0/maddpg", "marl", MARLSettings(algo="maddpg"), 1000)
    coord = job("s0/coordinator", "coordinator", CoordinatorSettings(), 100)
    coord_bc = job("s0/coordinator_bc", "coordinator", CoordinatorSettings(bc_decisions=10), 100)
    mappo1 = job("s1/mappo", "marl", MARLSettings(algo="mappo"), 1000)
    assert (mappo.kind, maddpg.kind, coord.kind, coord_bc.kind) == (
        "marl:mappo", "marl:maddpg", "coordinator", "coordinator+bc")
    rates = {"marl:mappo": 10.0, "marl:maddpg": 2.0,
             "coordinator": 5.0}  # 100 s, 500 s, 20 s; the bc variant has no rate
    order = longest_first([coord, mappo, maddpg, mappo1, coord_bc], rates)
    assert [j.key for j in order] == ["s0/coordinator_bc", "s0/maddpg", "s0/mappo", "s1/mappo",
                                      "s0/coordinator"]
    line = status_line(0, {}, [mappo, maddpg], rates, 2)
    assert line.endswith("ETA 5m00s")  # (100 + 500) s over 2 cores
