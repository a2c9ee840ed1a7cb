"""The training commands check their arguments, their config and their run folders before they
import torch, Stable-Baselines3 or Ray: each refusal below, in a fresh interpreter, leaves none
of them imported and stays far below 200 MB."""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
# the peak RSS from /proc (VmHWM: since exec; getrusage would count the forking parent's pages)
PROG = """import json, sys
from amot_mj.commands import main
rc = main(sys.argv[1:])
heavy = [m for m in ("torch", "stable_baselines3", "ray") if m in sys.modules]
hwm = [int(line.split()[1]) / 1024 for line in open("/proc/self/status")
       if line.startswith("VmHWM:")]
print(json.dumps({"rc": rc, "heavy": heavy, "rss_mb": hwm[0] if hwm else 0.0}))
"""


def refusal(tmp_path, *argv) -> tuple[dict, str]:
    env = {**os.environ, "PYTHONPATH": str(ROOT), "MUJOCO_GL": "egl"}
    res = subprocess.run([sys.executable, "-c", PROG, *map(str, argv)], capture_output=True,
                         text=True, cwd=tmp_path, env=env, timeout=120)
    assert res.returncode == 0, res.stderr
    return json.loads(res.stdout.strip().splitlines()[-1]), res.stderr


CASES = [
    (["train-marl", "--lr", "nan"], "--lr: invalid finite number"),
    (["train-marl", "--total-steps", "0"], "--total-steps 0 is out of range"),
    (["train-executor", "--k", "1", "1"], "more than once"),
    (["train-coordinator", "--hidden", "0"], "--hidden 0 is out of range"),
    (["train-coordinator", "--executors", "{tmp}/none"], "--executors {tmp}/none: no executor"),
    (["train-marl", "--runs-dir", "{tmp}/runs", "--run-name", "done"],
     "run folder {tmp}/runs/done exists"),
    (["train-executor", "--runs-dir", "{tmp}/runs", "--run-name", "done", "--k", "1", "2"],
     "run folder {tmp}/runs/done/k2 exists"),
    (["train-executor", "--runs-dir", "{tmp}/runs", "--run-name", "new", "--resume"],
     "has no config.json"),
    (["train-marl", "--runs-dir", "/proc/nope"], "--runs-dir: cannot write in /proc"),
    (["train-marl", "--preset", "{tmp}/neg.yaml"], "episode_steps=-5 is out of range"),
    (["train-marl", "--set", "bogus=1"], "unknown config field"),
    (["train-marl", "--runs-dir", "{tmp}/runs", "--run-name", "held"], "is in use"),
]


@pytest.mark.parametrize("argv, says", CASES, ids=[" ".join(c[0][:3]) for c in CASES])
def test_a_training_refusal_imports_no_torch(tmp_path, argv, says):
    from amot_mj.locks import hold_run

    (tmp_path / "neg.yaml").write_text("episode_steps: -5\n")
    for done in ("done", "done/k2"):
        (tmp_path / "runs" / done).mkdir(parents=True, exist_ok=True)
        (tmp_path / "runs" / done / "config.json").write_text("{}")
    argv = [a.replace("{tmp}", str(tmp_path)) for a in argv]
    with hold_run(tmp_path / "runs" / "held"):  # another training writes there
        out, err = refusal(tmp_path, *argv)
    assert out["rc"] == 2 and err.count("\n") == 1 and err.startswith("error: "), (out, err)
    assert says.replace("{tmp}", str(tmp_path)) in err, err
    assert out["heavy"] == [], f"imported {out['heavy']} before refusing"
    assert out["rss_mb"] < 200, out
    assert not (tmp_path / "runs" / "new").exists()
