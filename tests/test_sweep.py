"""The smoke sweep end to end on a local Ray: plan, interrupted runs resume, finished sweeps
retrain nothing, and the report (tables, paired CIs, figure, shipped seeds) is written."""

import json
import subprocess
import sys
from pathlib import Path

import pytest

from amot_mj.errors import ConfigError
from amot_mj.sweep import load_sweep, plan

ROOT = Path(__file__).resolve().parents[1]
SMOKE = ROOT / "sweeps" / "smoke.yaml"


def test_plan_matches_budgets_and_dependencies(tmp_path):
    spec = load_sweep(SMOKE)
    jobs = {j.key: j for j in plan(spec, tmp_path)}
    assert len(jobs) == 2 * (2 + 2 + 2)  # seeds x (executors + coordinators + mappo)
    coord = jobs["seed1/coordinator_n6m5"]
    assert coord.deps == ["seed1/executors/k1", "seed1/executors/k2"]
    # the baseline gets exactly the hierarchy's control steps: executors in full + decisions x 5
    ex = 2 * 256  # SB3 rounds each executor's 128 steps up to one rollout of 1 x 256
    assert jobs["seed0/mappo_n4m5"].total_steps == ex + 64 * 5
    assert "--seed" in jobs["seed1/mappo_n4m5"].args


@pytest.mark.parametrize("text,fragment", [("name: x\npresets: [n4m5]\nseeds: [0]\n"
                                            "methods: {ppo: {}}\n", "unknown method"),
                                           ("name: x\npresets: [n9m9]\nseeds: [0]\n"
                                            "methods: {}\n", "unknown preset"),
                                           ("name: x\nseeds: [0]\nmethods: {}\n", "missing"),
                                           ("name: x\npresets: [n4m5]\nseeds: [0]\n"
                                            "methods: {hrl: {}}\n", "executors")])
def test_bad_sweep_files(tmp_path, text, fragment):
    f = tmp_path / "s.yaml"
    f.write_text(text)
    with pytest.raises(ConfigError, match=fragment):
        load_sweep(f)


def sweep(*args):
    return subprocess.run([sys.executable, str(ROOT / "scripts" / "sweep.py"), str(SMOKE),
                           *map(str, args)], capture_output=True, text=True, cwd=ROOT, timeout=1200)


@pytest.mark.slow
def test_smoke_sweep_resumes_and_skips(tmp_path):
    runs, res = tmp_path / "runs", tmp_path / "res"
    spec = load_sweep(SMOKE)
    jobs = {j.key: j for j in plan(spec, runs)}
    # interrupt one training half way, as a killed run would leave it
    j = jobs["seed0/mappo_n4m5"]
    out = subprocess.run([sys.executable, *j.command()[1:], "--stop-after", "300"], cwd=ROOT,
                         capture_output=True, text=True, timeout=600)
    assert out.returncode == 0, out.stderr
    assert j.state() == "partial"
    out = sweep("--runs", runs, "--results", res)
    assert out.returncode == 0, out.stdout + out.stderr
    assert "1 to resume" in out.stdout
    assert all(job.state() == "done" for job in plan(spec, runs))
    rows = (j.run_dir / "progress.csv").read_text().splitlines()[1:]
    assert json.loads((j.run_dir / "summary.json").read_text())["num_timesteps"] >= j.total_steps
    assert len(rows) >= 2  # the resumed run appended to the same progress log
    for f in ("table1.md", "table1.json", "fig5.png", "shipped_seeds.json", "manifest.json"):
        assert (res / f).is_file(), f
    table = json.loads((res / "table1.json").read_text())
    assert set(table["results"]["n4m5"]["paired"]) == {"greedy", "mappo", "oracle"}
    assert (res / "progress" / "seed1" / "coordinator_n6m5" / "progress.csv").is_file()
    # a second run of the finished sweep retrains nothing and rewrites no checkpoint
    stamps = {p: p.stat().st_mtime_ns for p in runs.rglob("checkpoints/*")}
    out = sweep("--runs", runs, "--results", res, "--no-report")
    assert out.returncode == 0, out.stderr
    assert "0 to resume, 0 new" in out.stdout
    assert stamps == {p: p.stat().st_mtime_ns for p in runs.rglob("checkpoints/*")}
