"""The coordinator's per-target credit assignment (amot_mj/train/factored.py): runs through the
script, exports a policy the hierarchy loads, resumes, is deterministic, and learns."""

import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
import torch

from amot_mj.assets import assets_dir
from amot_mj.config import load_config
from amot_mj.envs import MultiCameraEnv
from amot_mj.policies import make_policy

ROOT = Path(__file__).resolve().parents[1]
EXECUTORS = assets_dir() / "policies" / "executors"
pytestmark = pytest.mark.slow


def train(tmp, name, *extra):
    args = ["--preset", "n4m5", "--executors", EXECUTORS, "--runs-dir", tmp, "--run-name", name,
            "--n-envs", "2", "--n-steps", "32", "--batch-size", "32", "--eval-episodes", "1",
            "--eval-every", "64", "--checkpoint-every", "64", "--credit", "per-target",
            "--row-context", "--no-progress", *extra]
    out = subprocess.run([sys.executable, str(ROOT / "scripts" / "train_coordinator.py"),
                          *map(str, args)], capture_output=True, text=True, cwd=ROOT, timeout=600)
    assert out.returncode == 0, out.stdout + out.stderr
    return Path(tmp) / name


def weights(run, which="final"):
    return torch.load(run / which / "policy.pt", weights_only=True)


def test_per_target_runs_exports_resumes_and_is_deterministic(tmp_path):
    a = train(tmp_path, "a", "--total-steps", "128")
    b = train(tmp_path, "b", "--total-steps", "128")
    wa, wb = weights(a), weights(b)
    assert all(torch.equal(wa[k], wb[k]) for k in wa)  # same seed, same weights
    assert json.loads((a / "summary.json").read_text())["num_timesteps"] == 128
    c = train(tmp_path, "c", "--total-steps", "128", "--seed", "1")
    assert not all(torch.equal(wa[k], weights(c)[k]) for k in wa)
    # interrupted after 64 decisions, then resumed to 128
    d = train(tmp_path, "d", "--total-steps", "128", "--stop-after", "64")
    assert json.loads((d / "checkpoints" / "latest.json").read_text())["num_timesteps"] == 64
    train(tmp_path, "d", "--total-steps", "128", "--resume")
    assert json.loads((d / "summary.json").read_text())["num_timesteps"] == 128
    # the exported coordinator is a hierarchy's coordinator like any other
    env = MultiCameraEnv(load_config("n4m5", episode_steps=10))
    policy = make_policy("hrl", env, path=a)
    obs, _ = env.reset(seed=0)
    policy.reset(seed=0)
    acts = policy.act(obs)
    assert set(acts) == set(env.possible_agents)


def test_per_target_credit_learns(tmp_path):
    """2,048 decisions lift the validation score of the pairwise coordinator well above where
    it starts (every bit a coin flip)."""
    run = train(tmp_path, "learn", "--total-steps", "2048", "--n-envs", "8", "--n-steps", "128",
                "--batch-size", "256", "--learning-rate", "1e-3", "--gamma", "0.9",
                "--eval-every", "100000", "--eval-episodes", "2")
    from amot_mj.evaluate import evaluate

    cfg = load_config("n4m5", episode_steps=100)
    trained = evaluate(cfg, "hrl", 3, path=run, progress=False, split="validation")
    rows = (run / "progress.csv").read_text().splitlines()[1:]
    first = 100 * np.mean([float(r.split(",")[3]) for r in rows[:8]])  # progress.csv: [0, 1]
    assert trained["vdm2c"]["mean"] > first + 3.0, (first, trained["vdm2c"]["mean"])
