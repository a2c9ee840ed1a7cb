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


def test_each_bit_learns_from_its_own_targets_advantage():
    """With an advantage for target 0 only, the surrogate's gradient reaches the logits of the
    bits (i, 0) and no other bit; with the same advantage for every target it is SB3's joint
    estimator (one advantage for all bits)."""
    from amot_mj.train.factored import per_target_surrogate

    n, m, b = 3, 4, 16
    rng = np.random.default_rng(0)
    logits = torch.tensor(rng.normal(size=(b, n * m)), requires_grad=True)
    g = torch.tensor(rng.integers(0, 2, (b, n * m)), dtype=torch.float64)
    old = -torch.nn.functional.binary_cross_entropy_with_logits(logits.detach(), g,
                                                                 reduction="none")
    adv = torch.zeros(b, m, dtype=torch.float64)
    adv[:, 0] = torch.tensor(rng.normal(size=b))
    bits = adv[:, None, :].expand(-1, n, -1).reshape(b, n * m)
    loss, _ = per_target_surrogate(logits, g, old, bits, 0.2)
    loss.backward()
    grad = logits.grad.reshape(b, n, m)
    assert grad[..., 0].abs().sum() > 0
    assert torch.all(grad[..., 1:] == 0)
    # one advantage for every bit: the joint estimator's gradient, bit for bit
    joint = torch.tensor(rng.normal(size=(b, 1))).expand(-1, n * m)
    l1 = logits.detach().clone().requires_grad_(True)
    per_target_surrogate(l1, g, old, joint, 0.2)[0].backward()
    l2 = logits.detach().clone().requires_grad_(True)
    ratio = torch.exp(-torch.nn.functional.binary_cross_entropy_with_logits(l2, g, reduction="none")
                      - old)
    (-torch.min(ratio * joint, torch.clamp(ratio, 0.8, 1.2) * joint).mean()).backward()
    assert torch.allclose(l1.grad, l2.grad)
