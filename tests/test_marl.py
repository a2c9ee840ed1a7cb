"""MAPPO and MADDPG: learn a tiny cooperative task, save/load round trip, script smoke runs."""

import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from amot_mj.config import load_config
from amot_mj.envs import MultiCameraEnv
from amot_mj.evaluate import evaluate, run_episode
from amot_mj.marl.maddpg import MADDPGConfig, train_maddpg
from amot_mj.marl.mappo import MAPPOConfig, train_mappo
from amot_mj.policies import make_policy
from amot_mj.policies.io import PolicyLoadError

ROOT = Path(__file__).resolve().parents[1]


def tiny_task():
    """Two cameras, low and at right angles, one target that stands still at the centre; the
    cameras start at random poses and must both turn to face it. Known answer: VDM2C -> ~1 once
    both face it (an optimal policy scores ~0.8 over 40 steps, a random one ~0.1)."""
    return load_config("n4m5", n_cameras=2, n_targets=1, mounts=[[0, 50], [50, 0]],
                       target_speed=0.0, episode_steps=40, camera_height=5, waypoint_margin=48,
                       tilt_range_deg=[-30, 10], camera_init="random")


@pytest.mark.parametrize("algo", ["mappo", "maddpg"])
def test_learns_tiny_cooperative_task(algo, tmp_path):
    cfg = tiny_task()
    if algo == "mappo":
        train_mappo(cfg, tmp_path / algo, MAPPOConfig(total_steps=20_000, rollout=40, hidden=32),
                    progress=False)
    else:
        train_maddpg(cfg, tmp_path / algo, MADDPGConfig(total_steps=16_000, hidden=32,
                                                        learning_starts=1000, train_every=1),
                     progress=False)
    r = evaluate(cfg, algo, episodes=10, seed=1_000_000, path=tmp_path / algo, progress=False)
    assert r["vdm2c"]["mean"] >= 60.0, r["vdm2c"]  # stated return: mean VDM2C >= 60 %
    # and the policy round-trips through its files: identical actions after reloading
    env = MultiCameraEnv(cfg)
    p1 = make_policy(algo, env, path=tmp_path / algo)
    p2 = make_policy(algo, env, path=tmp_path / algo)
    obs, _ = env.reset(seed=3)
    for _ in range(20):
        a1, a2 = p1.act(obs), p2.act(obs)
        assert a1 == a2
        obs, *_ = env.step(a1)
    # same seed, same trajectory
    assert run_episode(env, p1, 5) == run_episode(env, p2, 5)


def test_wrong_preset_is_refused(tmp_path):
    cfg = tiny_task()
    train_mappo(cfg, tmp_path / "m", MAPPOConfig(total_steps=800, rollout=50, hidden=8),
                progress=False)
    with pytest.raises(PolicyLoadError, match="n_cameras"):
        make_policy("mappo", MultiCameraEnv(load_config("n4m5")), path=tmp_path / "m")
    with pytest.raises(PolicyLoadError, match="not 'maddpg'"):
        make_policy("maddpg", MultiCameraEnv(cfg), path=tmp_path / "m")


@pytest.mark.parametrize("algo", ["mappo", "maddpg"])
def test_train_marl_script_smoke_and_resume(algo, tmp_path):
    def run(*args):
        out = subprocess.run([sys.executable, str(ROOT / "scripts" / "train_marl.py"), "--algo",
                              algo, "--preset", "n4m5", "--runs-dir", str(tmp_path),
                              "--n-envs", "2", "--hidden", "8", "--total-steps", "600",
                              "--checkpoint-every", "200", "--no-progress", *args],
                             capture_output=True, text=True, cwd=ROOT, timeout=600)
        assert out.returncode == 0, out.stdout + out.stderr
        return out.stdout
    run("--stop-after", "300")
    latest = tmp_path / f"{algo}_n4m5" / "checkpoints" / "latest.json"
    first = json.loads(latest.read_text())["num_timesteps"]
    assert 300 <= first < 600
    out = run("--resume")
    assert json.loads(latest.read_text())["num_timesteps"] >= 600 and "steps" in out
    assert (tmp_path / f"{algo}_n4m5" / "final" / "policy.pt").is_file()
    r = evaluate(load_config("n4m5", episode_steps=10), algo, 1, path=tmp_path / f"{algo}_n4m5",
                 progress=False)
    assert 0.0 <= r["vdm2c"]["mean"] <= 100.0
    assert np.isfinite(r["m2c"]["mean"])
