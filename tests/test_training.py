"""Tiny end-to-end training runs through the scripts, resume, save/load, shape checks."""

import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from stable_baselines3 import PPO

from amot_mj.config import load_config
from amot_mj.envs import ExecutorEnv, MultiCameraEnv
from amot_mj.policies import make_policy
from amot_mj.policies.hierarchical import ExecutorBank
from amot_mj.policies.io import PolicyLoadError, export_sb3_policy, load_policy
from amot_mj.policies.sb3_checkpoints import safe_sb3_load

ROOT = Path(__file__).resolve().parents[1]
pytestmark = pytest.mark.slow  # training runs through the scripts
TINY = ["--n-envs", "2", "--no-progress", "--net-arch", "16"]


def run(script, *args):
    out = subprocess.run([sys.executable, str(ROOT / "scripts" / script), *map(str, args)],
                         capture_output=True, text=True, cwd=ROOT, timeout=600)
    assert out.returncode == 0, out.stdout + out.stderr
    return out.stdout


@pytest.fixture(scope="module")
def executors(tmp_path_factory):
    runs = tmp_path_factory.mktemp("runs")
    run("train_executor.py", "--k", 1, 2, 3, "--runs-dir", runs, "--total-steps", 512,
        "--eval-every", 256, "--checkpoint-every", 256, "--episode-steps", 40, "--eval-episodes", 1,
        *TINY)
    return runs / "executors"


def test_executor_run_layout(executors):
    for k in (1, 2, 3):
        d = executors / f"k{k}"
        for f in ("config.json", "progress.csv", "checkpoints/latest.zip", "best/policy.pt",
                  "best/policy.json", "best/metrics.json", "final/policy.pt", "summary.json"):
            assert (d / f).is_file(), d / f
        assert json.loads((d / "summary.json").read_text())["num_timesteps"] == 512
        assert any((d / "tb").rglob("events.out.tfevents*"))


def test_resume_continues_step_count(tmp_path):
    args = ["--k", 1, "--runs-dir", tmp_path, "--total-steps", 1024, "--eval-every", 512,
            "--checkpoint-every", 256, "--episode-steps", 40, "--eval-episodes", 1, *TINY]
    run("train_executor.py", *args, "--stop-after", 512)
    latest = tmp_path / "executors" / "k1" / "checkpoints" / "latest.json"
    assert json.loads(latest.read_text())["num_timesteps"] == 512
    with pytest.raises(AssertionError, match="exists"):
        run("train_executor.py", *args)  # refuses to overwrite
    out = run("train_executor.py", *args, "--resume")
    assert "1024 steps" in out
    assert json.loads(latest.read_text())["num_timesteps"] == 1024
    rows = (tmp_path / "executors" / "k1" / "progress.csv").read_text().splitlines()
    steps = [int(r.split(",")[0]) for r in rows[1:]]
    assert steps == sorted(steps) and steps[-1] > 512


def test_resume_with_other_settings_is_refused(tmp_path):
    args = ["--k", 1, "--runs-dir", tmp_path, "--total-steps", 256, "--episode-steps", 40,
            "--eval-episodes", 1, *TINY]
    run("train_executor.py", *args)
    with pytest.raises(AssertionError, match="other settings"):
        run("train_executor.py", *args[:-1], "32", "--resume")


def test_coordinator_and_hrl_end_to_end(executors, tmp_path):
    out = run("train_coordinator.py", "--preset", "n4m5", "--executors", executors, "--runs-dir",
              tmp_path, "--total-steps", 256, "--eval-every", 128, "--checkpoint-every", 128,
              "--eval-episodes", 1, *TINY)
    assert "coordinator n4m5" in out
    coord = tmp_path / "coordinator_n4m5"
    assert (coord / "best" / "policy.pt").is_file()
    out = run("evaluate.py", "--preset", "n4m5", "--methods", "hrl", "--path", coord,
              "--episodes", 1, "--episode-steps", 20, "--no-progress")
    assert "hrl n4m5: VDM2C" in out
    # a coordinator for 4 cameras refuses a 6-camera environment, naming the field
    env6 = MultiCameraEnv(load_config("n6m5"))
    with pytest.raises(PolicyLoadError, match="n_cameras"):
        make_policy("hrl", env6, path=coord)


@pytest.mark.parametrize("phase", ["executor", "coordinator"])
def test_worker_processes_give_the_same_weights(phase, executors, tmp_path):
    """Stepping the copies in 2 worker processes (ShardedVecEnv) trains exactly what stepping
    them in this process does: same seed, same trajectory, same weights."""
    import torch

    from amot_mj.train.phases import train_coordinator, train_executor

    cfg = load_config("n4m5", episode_steps=30)
    weights = []
    for workers in (0, 2):
        run_dir = tmp_path / f"w{workers}"
        common = dict(n_envs=3, seed=1, progress=False, eval_episodes=1, eval_every=10**6,
                      checkpoint_every=10**6, workers=workers)
        if phase == "executor":
            train_executor(cfg.replace(executor_targets="coverable"), 2, run_dir, 384,
                           hyper={"net_arch": [16], "n_steps": 64, "batch_size": 64}, **common)
        else:
            train_coordinator(cfg, executors, run_dir, 96,
                              hyper={"n_steps": 16, "batch_size": 24, "hidden": 16}, **common)
        weights.append(torch.load(run_dir / "final" / "policy.pt", weights_only=True))
    a, b = weights
    flat = a.get("policy", a)
    assert all(torch.equal(flat[k], b.get("policy", b)[k]) for k in flat)


def test_batched_executor_inference_equals_per_camera(executors):
    cfg = load_config("n6m6")
    bank = ExecutorBank.load(executors, cfg)
    rng = np.random.default_rng(0)
    for _ in range(20):
        rp = rng.normal(0, 1.5, (6, 6, 3)).astype(np.float32)
        assign = rng.random((6, 6)) < 0.35
        batched = bank.act(rp, assign)
        from amot_mj.control import select_assigned
        mask = select_assigned(rp, assign, bank.k_max)
        single = [bank.act_one(rp[i], np.flatnonzero(mask[i])) for i in range(6)]
        assert batched.tolist() == single


def test_save_load_round_trip_identical_actions(tmp_path):
    env = ExecutorEnv(load_config("n4m5"), k=2)
    model = PPO("MlpPolicy", env, n_steps=64, batch_size=64, seed=0, device="cpu",
                policy_kwargs={"net_arch": [16]})
    model.learn(64)
    export_sb3_policy(model, tmp_path / "p")
    loaded = load_policy(tmp_path / "p")
    obs = np.random.default_rng(1).normal(0, 1, (200, 6)).astype(np.float32)
    a1, _ = model.predict(obs, deterministic=True)
    a2, _ = loaded.predict(obs, deterministic=True)
    assert np.array_equal(a1, a2)
    model.save(tmp_path / "ckpt.zip")
    again = safe_sb3_load(PPO, tmp_path / "ckpt.zip", env, {"lr_schedule": 3e-4, "clip_range": 0.2},
                          {"policy_kwargs": {"net_arch": [16]}})
    assert np.array_equal(again.predict(obs, deterministic=True)[0], a1)


def test_mismatched_and_corrupt_policies(executors, tmp_path):
    # a k=2 executor offered as the k=1 model
    (tmp_path / "k1.pt").write_bytes((executors / "k2" / "best" / "policy.pt").read_bytes())
    (tmp_path / "k1.json").write_text((executors / "k2" / "best" / "policy.json").read_text())
    with pytest.raises(PolicyLoadError, match="observation shape"):
        ExecutorBank.load(tmp_path, load_config("n4m5"))
    # weights for other shapes than the JSON says
    (tmp_path / "k1.json").write_text((executors / "k1" / "best" / "policy.json").read_text())
    with pytest.raises(PolicyLoadError, match="other network shapes"):
        load_policy(tmp_path / "k1")
    (tmp_path / "k1.pt").write_bytes(b"not a torch file")
    with pytest.raises(PolicyLoadError, match="corrupt"):
        load_policy(tmp_path / "k1")
    (tmp_path / "bad.zip").write_bytes(b"PK\x03\x04 truncated")
    with pytest.raises(PolicyLoadError, match="corrupt or truncated"):
        safe_sb3_load(PPO, tmp_path / "bad.zip", ExecutorEnv(load_config("n4m5"), 1), {})


def test_the_imitation_phase_counts_in_the_recorded_wall_time(tmp_path):
    """An imitating run's recorded wall time (summary and checkpoint) includes its imitation
    phase, which init.json times: the sweep's recorded core-hours are the whole training."""
    import json

    from amot_mj.config import load_config
    from amot_mj.marl.mappo import MAPPOConfig, train_mappo
    from amot_mj.train.phases import train_executor

    cfg = load_config("n4m5", episode_steps=20)
    ex = train_executor(cfg, 1, tmp_path / "ex", 128, n_envs=1, eval_episodes=1,
                        hyper={"n_steps": 64, "batch_size": 64, "net_arch": [8],
                               "bc_steps": 200, "bc_epochs": 2}, progress=False,
                        checkpoint_every=64, eval_every=128)
    mp = train_mappo(cfg, tmp_path / "mp", MAPPOConfig(total_steps=160, n_envs=2, rollout=10,
                                                       hidden=8, bc_steps=40, bc_epochs=2,
                                                       checkpoint_every=40), progress=False)
    for res, run in ((ex, tmp_path / "ex"), (mp, tmp_path / "mp")):
        init = json.loads((run / "init.json").read_text())["init_wall_s"]
        latest = json.loads((run / "checkpoints" / "latest.json").read_text())["wall_s"]
        assert 0 < init < res["wall_s"] and latest >= init, (run, init, res["wall_s"])
        rows = (run / "progress.csv").read_text().splitlines()[1:]
        assert rows and float(rows[0].split(",")[1]) >= init  # the clock starts before imitation
