"""The batched MuJoCo Warp backend (amot_mj/envs/warp.py) on the CPU: equivalence with
MultiCameraEnv, resets, the device-resident MAPPO loop and MAPPO's known-answer task on the
batched path."""

import numpy as np
import pytest
import torch

pytest.importorskip("mujoco_warp")

from amot_mj.config import load_config  # noqa: E402
from amot_mj.envs import MultiCameraEnv  # noqa: E402
from amot_mj.envs.warp import BatchedMultiCameraEnv  # noqa: E402


@pytest.mark.slow
def test_batched_world_equals_multicamera_env_for_300_steps():
    """World k, given a native env's state, waypoints and actions, has the same coverage matrix
    at every step and VDM2C within 1e-4 (float32 against float64)."""
    cfg = load_config("n6m6", detector="none")
    batch = BatchedMultiCameraEnv(cfg, 3, "cpu")
    batch.reset(seed=0)
    natives = {}
    for k, seed in ((0, 11), (2, 12)):
        env = MultiCameraEnv(cfg)
        env.reset(seed=seed)
        s = env.sim
        batch.set_state(k, s.grid_idx.copy(), s.target_pos[:, :2].copy(), s.waypoints.copy())
        natives[k] = env
    rng = np.random.default_rng(0)
    worst = 0.0
    for t in range(300):
        actions = rng.integers(0, 9, size=(3, cfg.n_cameras))
        _, reward, _, trunc, info = batch.step(torch.as_tensor(actions))
        for k, env in natives.items():
            env.step_array(actions[k])
            batch.set_waypoints(k, env.sim.waypoints)  # the native env's next waypoints
            g = env.geometry
            assert np.array_equal(info["coverage_matrix"][k].numpy(), g.covered), (t, k)
            worst = max(worst, abs(float(info["vdm2c"][k]) - g.metrics["vdm2c"]))
            assert float(reward[k]) == float(info["vdm2c"][k])
            np.testing.assert_allclose(batch.cam_xpos[k].numpy(), env.sim.cam_xpos, atol=1e-3)
    assert worst <= 1e-4, worst
    assert bool(trunc.all())  # the 300th step ends every episode (episode_steps = 300)


@pytest.mark.slow
def test_shapes_seeds_and_autoreset():
    cfg = load_config("n4m5", episode_steps=5, detector="none")
    a = BatchedMultiCameraEnv(cfg, 4, "cpu")
    b = BatchedMultiCameraEnv(cfg, 4, "cpu")
    obs_a, info = a.reset(seed=3)
    obs_b, _ = b.reset(seed=3)
    assert obs_a.shape == (4, 4, 15) and obs_a.dtype == torch.float32
    assert info["coverage_matrix"].shape == (4, 4, 5) and info["vdm2c"].shape == (4,)
    assert a.cam_xpos.shape == (4, 4, 3) and a.cam_xmat.shape == (4, 4, 9)
    assert a.target_pos.shape == (4, 5, 3)
    # the attributes share memory with Warp's arrays: no copies
    assert a.cam_xpos.data_ptr() >= a.physics._cam_xpos.data_ptr() and a.cam_xpos._base is not None
    assert a.target_pos._base is not None
    assert torch.equal(obs_a, obs_b)  # same seed, same batch
    assert not torch.equal(obs_a, b.reset(seed=4)[0])
    assert not torch.equal(obs_a[0], obs_a[1])  # worlds draw from streams of their own
    wide = BatchedMultiCameraEnv(cfg, 7, "cpu")
    assert torch.equal(wide.reset(seed=3)[0][:4], obs_a)  # world k's stream ignores the size
    b.reset(seed=3)
    acts = torch.as_tensor(np.random.default_rng(0).integers(0, 9, (5, 4, 4)))
    for t in range(5):
        oa, ra, _, ta, ia = a.step(acts[t])
        ob, rb, _, tb, _ = b.step(acts[t])
        assert torch.equal(oa, ob) and torch.equal(ra, rb)
    assert bool(ta.all()) and "final_obs" in ia
    assert int(a.t.max()) == 0  # every world reset itself at the end of its episode
    assert not torch.equal(ia["final_obs"], oa)
    with pytest.raises(ValueError, match="shape"):
        a.step(torch.zeros(3, 4, dtype=torch.long))
    with pytest.raises(ValueError, match="0..8"):
        a.step(torch.full((4, 4), 9))
    with pytest.raises(ValueError, match="occluders"):
        BatchedMultiCameraEnv(load_config("n4m5-occ"), 2)


def test_batched_vec_keeps_tensors_on_the_device_and_mappo_is_deterministic(tmp_path):
    from amot_mj.envs.warp_vec import BatchedVec
    from amot_mj.marl.mappo import MAPPOConfig, train_mappo

    cfg = load_config("n4m5", episode_steps=30)
    vec = BatchedVec(cfg, 3, seed=0)
    obs, info = vec.reset()
    out = vec.step(torch.zeros((3, vec.n), dtype=torch.long))
    info1 = out[4]
    for x in (obs, info["state"], *out[:4], info1["state"], info1["final_obs"],
              info1["final_state"]):
        assert isinstance(x, torch.Tensor) and x.device == vec.device  # no host copies
    assert out[0].shape == (3, vec.n, 3 * vec.m) and out[3].dtype == torch.bool
    assert out[1].shape == out[2].shape == out[3].shape == (3, vec.n)
    for _ in range(29):
        *_, trunc, info1 = vec.step(torch.zeros((3, vec.n), dtype=torch.long))
    assert len(info1["episodes"]) == 3 and vec.episodes == 6  # every world ended at step 30
    assert trunc.all()

    hp = MAPPOConfig(total_steps=240, n_envs=3, rollout=40, hidden=8, seed=1)
    weights = []
    for run in ("a", "b"):
        train_mappo(cfg, tmp_path / run, hp, progress=False, backend="warp", device="cpu")
        weights.append(torch.load(tmp_path / run / "checkpoints" / "latest.pt",
                                  weights_only=True)["agent"])
    assert all(torch.equal(weights[0][k], weights[1][k]) for k in weights[0])  # same seed


@pytest.mark.slow
def test_mappo_learns_the_known_answer_task_on_the_batched_path(tmp_path):
    from amot_mj.evaluate import evaluate
    from amot_mj.marl.mappo import MAPPOConfig, train_mappo

    # test_marl.tiny_task: two low cameras at right angles, one still target at the centre
    cfg = load_config("n4m5", n_cameras=2, n_targets=1, mounts=[[0, 50], [50, 0]],
                      target_speed=0.0, episode_steps=40, camera_height=5, waypoint_margin=48,
                      tilt_range_deg=[-30, 10], camera_init="random", detector="none")
    train_mappo(cfg, tmp_path / "mappo", MAPPOConfig(total_steps=20_000, rollout=40, hidden=32),
                progress=False, backend="warp", device="cpu")
    r = evaluate(cfg, "mappo", episodes=10, seed=1_000_000, path=tmp_path / "mappo",
                 progress=False)
    assert r["vdm2c"]["mean"] >= 60.0, r["vdm2c"]  # the native test's stated return


@pytest.mark.slow
def test_train_marl_script_on_the_warp_backend(tmp_path):
    import json
    import subprocess
    import sys
    from pathlib import Path

    root = Path(__file__).resolve().parents[1]
    script = str(root / "scripts" / "train_marl.py")
    out = subprocess.run([sys.executable, script, "--algo", "mappo", "--backend", "warp",
                          "--num-worlds", "3", "--total-steps", "600", "--hidden", "8",
                          "--runs-dir", str(tmp_path), "--no-progress"],
                         capture_output=True, text=True, cwd=root, timeout=600)
    assert out.returncode == 0, out.stdout + out.stderr
    meta = json.loads((tmp_path / "mappo_n4m5" / "config.json").read_text())
    assert meta["backend"] == {"kind": "warp", "device": "cpu"} and meta["hp"]["n_envs"] == 3
    bad = subprocess.run([sys.executable, script, "--algo", "maddpg", "--backend", "warp"],
                         capture_output=True, text=True, cwd=root, timeout=120)
    assert bad.returncode == 2 and "MAPPO only" in bad.stderr + bad.stdout


@pytest.mark.parametrize("preset", ["n4m5", "n6m6", "n4m7"])
def test_the_world_bytes_bound_is_below_a_probe_of_mujoco_warp(preset):
    """Every array the lower bound counts is in MuJoCo Warp's data with at least that many
    bytes, so the bound that refuses a batch before Warp is imported never exceeds the exact
    count; the exact check then refuses what the bound let through."""
    import mujoco_warp as mjw
    import warp as wp

    from amot_mj.devices import (
        WORLD_ARRAYS,
        check_world_memory,
        world_bytes_at_least,
    )
    from amot_mj.errors import UsageError
    from amot_mj.sim.simulation import Simulation

    sim = Simulation(load_config(preset))
    sim.reset(np.random.default_rng(0))
    with wp.ScopedDevice("cpu"):
        probe = mjw.put_data(sim.model, sim.data, nworld=1)
    arrays = {k: v for k, v in vars(probe).items() if isinstance(v, wp.array)}
    for field, size, k in WORLD_ARRAYS:
        assert field in arrays, field
        assert arrays[field].capacity >= 4 * k * getattr(sim.model, size), field
    exact = sum(v.capacity for v in arrays.values())
    bound = world_bytes_at_least(sim.model)
    assert 0 < bound <= exact
    with pytest.raises(UsageError, match="at least"):  # the bound alone refuses
        check_world_memory(sim.model, 10, "cpu", free=4 * 10 * bound - 1)
    check_world_memory(sim.model, 10, "cpu", free=4 * 10 * bound)  # the bound lets it through
    with pytest.raises(UsageError, match="about"):  # and the exact count refuses it
        check_world_memory(sim.model, 10, "cpu", exact, free=4 * 10 * bound)


def test_a_refused_batch_imports_neither_torch_nor_warp():
    """The batch's checks (worlds, memory by the bound, device, occluders) come before the
    imports that take seconds."""
    import subprocess
    import sys

    code = ("import sys\nfrom amot_mj.envs.warp import BatchedMultiCameraEnv as B\n"
            "for args in (('n4m5', 10 ** 9), ('n4m5', 2, 'cuda:7'), ('n4m5-occ', 2)):\n"
            "    try:\n        B(*args)\n    except Exception as e:\n"
            "        print(type(e).__name__)\n"
            "print('torch' in sys.modules, 'warp' in sys.modules)")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                         timeout=120)
    assert out.stdout.split() == ["UsageError", "UsageError", "ConfigError", "False", "False"], \
        out.stderr
