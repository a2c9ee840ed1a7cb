"""kill -9 at a random moment of a training, then --resume: the learning curve has no gap and no
duplicate row, and the run ends as a resume from the same checkpoint always does.

What "the same weights" can mean differs by trainer (README, Errors and limits): a resumed run
restarts its environment copies at the checkpoint (no trainer saves the copies' mid-episode
states), so it is compared bit for bit with another resume of the same checkpoint, and MAPPO
also with a run stopped at that step by ``--stop-after`` and resumed."""

import os
import random
import shutil
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest
import torch

from amot_mj.io import read_json

ROOT = Path(__file__).resolve().parents[1]
pytestmark = pytest.mark.slow


def cmd(script, *args):
    return [sys.executable, str(ROOT / "scripts" / script), *map(str, args)]


def run(script, *args):
    out = subprocess.run(cmd(script, *args), capture_output=True, text=True, cwd=ROOT, timeout=300)
    assert out.returncode == 0, out.stdout + out.stderr
    return out


def run_here(script, *args):
    """The script's ``main`` in this process (the same code, without an interpreter's start)."""
    import importlib.util

    from amot_mj.cli import run_main

    spec = importlib.util.spec_from_file_location(f"script_{Path(script).stem}",
                                                  ROOT / "scripts" / script)
    mod = importlib.util.module_from_spec(spec)
    sys.modules[spec.name] = mod
    spec.loader.exec_module(mod)
    assert run_main(mod.main, [str(a) for a in args]) == 0


def kill_at_random(script, args, run_dir: Path, seed: int) -> None:
    """Start the training, wait until it has written its first progress row, then kill -9 it
    after a random delay (seeded, so a failure can be replayed)."""
    p = subprocess.Popen(cmd(script, *args), cwd=ROOT, stdout=subprocess.DEVNULL,
                         stderr=subprocess.PIPE, start_new_session=True)
    t0 = time.monotonic()
    while p.poll() is None and time.monotonic() - t0 < 120:
        f = run_dir / "progress.csv"
        if f.is_file() and f.stat().st_size > 60:
            break
        time.sleep(0.02)
    time.sleep(random.Random(seed).uniform(0.0, 1.5))
    if p.poll() is None:
        os.kill(p.pid, signal.SIGKILL)
    p.wait(timeout=60)
    p.stderr.close()


def progress_steps(run_dir: Path) -> list[int]:
    rows = (run_dir / "progress.csv").read_text().splitlines()
    assert rows[0] == "env_steps,wall_s,episode_reward,episode_vdm2c"
    return [int(r.split(",")[0]) for r in rows[1:]]


def assert_curve(run_dir: Path, episode_env_steps: int, n_envs: int, total_env_steps: int):
    """One row per copy per episode, at every multiple of the episode's env steps up to the
    total: no gap, no duplicate."""
    want = [s for s in range(episode_env_steps, total_env_steps + 1, episode_env_steps)
            for _ in range(n_envs)]
    assert progress_steps(run_dir) == want


def weights(run_dir: Path, which="final") -> dict:
    return torch.load(run_dir / which / "policy.pt", weights_only=True)


def flat(d, prefix=""):
    out = {}
    for k, v in d.items():
        if isinstance(v, dict):
            out.update(flat(v, f"{prefix}{k}."))
        else:
            out[prefix + k] = v
    return out


def assert_same(a: dict, b: dict):
    a, b = flat(a), flat(b)
    assert a.keys() == b.keys()
    for k in a:
        assert torch.equal(a[k], b[k]), k


def kill_and_resume_twice(tmp_path, script, args, run_name, seed):
    """Kill a run at random, copy it, resume both copies: the two final policies."""
    run_dir = tmp_path / "runs" / run_name
    kill_at_random(script, args, run_dir, seed)
    rec = run_dir / "checkpoints" / "latest.json"
    killed_at = read_json(rec, "record")["num_timesteps"] if rec.is_file() else 0
    twin = tmp_path / "twin"
    shutil.copytree(tmp_path / "runs", twin)
    run(script, *args, "--resume")
    twin_args = [str(twin) if str(a) == str(tmp_path / "runs") else a for a in args]
    run_here(script, *twin_args, "--resume")
    return run_dir, twin / Path(run_dir).relative_to(tmp_path / "runs"), killed_at


def test_kill_executor_training_then_resume(tmp_path):
    # 32-step episodes: a rollout (256 steps x 2 copies) holds 8 of them, so every checkpoint
    # falls on an episode boundary and the curve of a resumed run is the uninterrupted one's
    args = ["--k", 1, "--runs-dir", tmp_path / "runs", "--total-steps", 2048, "--n-envs", 2,
            "--net-arch", 8, "--episode-steps", 32, "--checkpoint-every", 512, "--eval-every",
            10 ** 6, "--eval-episodes", 1, "--no-progress"]
    a, b, _ = kill_and_resume_twice(tmp_path, "train_executor.py", args, "executors/k1", 1)
    assert_curve(a, 64, 2, 2048)
    assert_curve(b, 64, 2, 2048)
    assert read_json(a / "summary.json", "summary")["num_timesteps"] == 2048
    assert_same(weights(a), weights(b))


def test_kill_coordinator_training_then_resume(tmp_path):
    cfg = tmp_path / "c8.yaml"  # 40 control steps = 8 decisions an episode
    cfg.write_text((ROOT / "amot_mj" / "presets" / "n4m5.yaml").read_text()
                   .replace("name: n4m5", "name: c8") + "\nepisode_steps: 40\n")
    assert "episode_steps: 40" in cfg.read_text()
    args = ["--preset", cfg, "--executors", ROOT / "assets" / "policies" / "executors",
            "--runs-dir", tmp_path / "runs", "--total-steps", 384, "--n-envs", 2, "--n-steps", 16,
            "--batch-size", 16, "--checkpoint-every", 32, "--eval-every", 10 ** 6,
            "--eval-episodes", 1, "--no-progress"]
    a, b, _ = kill_and_resume_twice(tmp_path, "train_coordinator.py", args, "coordinator_c8", 2)
    assert_curve(a, 8 * 2 * 5, 2, 384 * 5)  # rows in control steps: decisions x 5
    assert_curve(b, 8 * 2 * 5, 2, 384 * 5)
    assert_same(weights(a, "final"), weights(b, "final"))


def test_kill_mappo_training_then_resume(tmp_path):
    cfg = tmp_path / "m10.yaml"  # 10-step episodes: a rollout (100 steps a copy) holds 10
    cfg.write_text("name: m10\nepisode_steps: 10\n")
    common = ["--preset", cfg, "--n-envs", 2, "--hidden", 8, "--total-steps", 1600,
              "--checkpoint-every", 200, "--no-progress"]
    args = [*common, "--runs-dir", tmp_path / "runs"]
    a, b, killed_at = kill_and_resume_twice(tmp_path, "train_marl.py", args, "mappo_m10", 3)
    assert_curve(a, 20, 2, 1600)
    assert_curve(b, 20, 2, 1600)
    assert_same(weights(a), weights(b))
    # MAPPO's checkpoint holds its whole state: a run stopped cleanly at the killed run's last
    # checkpoint (or never started, where the kill came before the first), then resumed, ends
    # with the same weights
    stop = tmp_path / "stop"
    if killed_at:
        run_here("train_marl.py", *common, "--runs-dir", stop, "--stop-after", killed_at)
        run_here("train_marl.py", *common, "--runs-dir", stop, "--resume")
    else:
        run_here("train_marl.py", *common, "--runs-dir", stop)
    assert_curve(stop / "mappo_m10", 20, 2, 1600)
    assert_same(weights(a), weights(stop / "mappo_m10"))
