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


@pytest.mark.slow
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


@pytest.mark.slow
@pytest.mark.parametrize("algo", ["mappo", "maddpg"])
def test_train_marl_script_smoke_and_resume(algo, tmp_path):
    def run(*args):
        out = subprocess.run([sys.executable, str(ROOT / "scripts" / "train_marl.py"), "--algo",
                              algo, "--preset", "n4m5", "--runs-dir", str(tmp_path),
                              "--n-envs", "2", "--hidden", "8", "--total-steps", "600",
                              "--checkpoint-every", "200", "--no-progress", "--set", "episode_steps=100",
                              *args],
                             capture_output=True, text=True, cwd=ROOT, timeout=600)
        assert out.returncode == 0, out.stdout + out.stderr
        return out.stdout
    run("--stop-after", "300")
    latest = tmp_path / f"{algo}_n4m5" / "checkpoints" / "latest.json"
    first = json.loads(latest.read_text())["num_timesteps"]
    assert 300 <= first < 600
    out = run("--resume")
    assert json.loads(latest.read_text())["num_timesteps"] >= 600 and "steps" in out
    run_dir = tmp_path / f"{algo}_n4m5"
    recent = json.loads((run_dir / "summary.json").read_text())["recent_vdm2c"]
    assert recent is not None  # episodes of 100 steps ended
    again = run("--resume")  # a finished run resumed: its recent episodes are still reported
    assert "nan" not in again and "recent training VDM2C" in again, again
    # the same episodes, read back from progress.csv (which keeps 5 decimals)
    resumed = json.loads((run_dir / "summary.json").read_text())["recent_vdm2c"]
    assert resumed == pytest.approx(recent, abs=1e-5)
    # the exported policy is the checkpointed one, and it acts the same after reloading
    import torch

    ckpt = torch.load(run_dir / "checkpoints" / "latest.pt", weights_only=True)
    final = torch.load(run_dir / "final" / "policy.pt", weights_only=True)
    key, ck = ("actor", ckpt["agent"]) if algo == "mappo" else ("actors", ckpt["actors"])
    prefix = "actor." if algo == "mappo" else ""
    for name, w in final[key].items():
        assert torch.equal(w, ck[prefix + name]), name
    cfg = load_config("n4m5", episode_steps=10)
    r1 = evaluate(cfg, algo, 2, path=run_dir, progress=False)
    r2 = evaluate(cfg, algo, 2, path=run_dir, progress=False)
    assert r1["per_episode"] == r2["per_episode"]


def test_vec_autoreset_and_final_observation():
    from amot_mj.envs.team_vector import episode_ends
    from amot_mj.marl.team_envs import VecMultiCamera

    cfg = load_config("n4m5", episode_steps=5)
    vec = VecMultiCamera(cfg, n_envs=2, seed=0, stream="mappo")
    obs, info = vec.reset()
    assert vec.possible_agents == MultiCameraEnv(cfg).possible_agents
    rng = np.random.default_rng(0)
    acts = rng.integers(0, 9, size=(5, 2, 4))
    # the same episodes, stepped one by one in plain environments
    from amot_mj import seeds

    ref = [MultiCameraEnv(cfg) for _ in range(2)]
    ref_obs = [r.reset(seed=seeds.training_seed("mappo", 0, k))[0] for k, r in enumerate(ref)]
    assert np.array_equal(obs[1], np.stack([ref_obs[1][a] for a in ref[1].possible_agents]))
    returns = np.zeros(2)
    for t in range(5):
        obs, rewards, term, trunc, info = vec.step(acts[t])
        rew, done, finished = rewards[:, 0], episode_ends(term, trunc), info["episodes"]
        final_obs, final_state = info["final_obs"], info["final_state"]
        for k in range(2):
            o, r, *_ = ref[k].step({a: int(x) for a, x in zip(ref[k].possible_agents, acts[t, k],
                                                              strict=True)})
            returns[k] += r["cam0"]
            assert rew[k] == r["cam0"]
            if t < 4:
                assert not done[k] and not final_obs[k].any()
                assert np.array_equal(obs[k], np.stack([o[a] for a in ref[k].possible_agents]))
            else:
                assert done[k]
                # final = the state the episode was cut at; obs = the next episode's first
                assert np.array_equal(final_obs[k], np.stack([o[a] for a in ref[k].possible_agents]))
                assert np.array_equal(final_state[k], ref[k].state())
                nxt, _ = MultiCameraEnv(cfg).reset(seed=seeds.training_seed("mappo", 0, 2 + k))
                assert np.array_equal(obs[k], np.stack([nxt[a] for a in ref[k].possible_agents]))
    assert [f[0] for f in finished] == pytest.approx(returns.tolist())
    assert [f[1] for f in finished] == pytest.approx((returns / 5).tolist())


def test_gae_bootstraps_at_truncation():
    from amot_mj.marl.common import gae

    rewards = np.array([[1.0], [1.0], [1.0]], np.float32)
    values = np.array([[0.5], [0.5], [0.5], [9.0]], np.float32)
    dones = np.array([[0.0], [1.0], [0.0]], np.float32)  # the episode is cut after step 1
    boot = np.array([[0.0], [2.0], [0.0]], np.float32)  # V(state it was cut at)
    adv = gae(rewards, values, dones, boot, gamma=0.9, lam=0.8)
    a2 = 1 + 0.9 * 9.0 - 0.5  # the new episode bootstraps from values[T]
    a1 = 1 + 0.9 * 2.0 - 0.5  # from the cut state's value, not the next episode's first
    a0 = (1 + 0.9 * 0.5 - 0.5) + 0.9 * 0.8 * a1
    assert adv[:, 0].tolist() == pytest.approx([a0, a1, a2])


def test_sharded_copies_step_exactly_like_in_process_copies():
    from amot_mj.marl.team_envs import ShardedVecMultiCamera, VecMultiCamera

    cfg = load_config("n4m5", episode_steps=7)
    a, b = VecMultiCamera(cfg, 3, seed=2), ShardedVecMultiCamera(cfg, 3, seed=2, workers=2)
    try:
        (oa, ia), (ob, ib) = a.reset(), b.reset()
        assert np.array_equal(oa, ob) and np.array_equal(ia["state"], ib["state"])
        rng = np.random.default_rng(0)
        for _ in range(16):  # two episode ends: the resets draw the same seeds
            act = rng.integers(0, 9, size=(3, 4))
            ra, rb = a.step(act), b.step(act)
            for x, y in zip(ra[:4], rb[:4], strict=True):
                assert np.array_equal(x, y)
            for key in ("state", "final_obs", "final_state"):
                assert np.array_equal(ra[4][key], rb[4][key])
            assert ra[4]["episodes"] == rb[4]["episodes"]
        assert a.episodes == b.episodes == 9
    finally:
        b.close()


@pytest.mark.parametrize("algo", ["mappo", "maddpg"])
def test_worker_processes_train_the_same_weights(algo, tmp_path):
    import torch

    cfg = load_config("n4m5", episode_steps=20)
    weights = []
    for workers in (0, 2):
        if algo == "mappo":
            train_mappo(cfg, tmp_path / f"w{workers}", MAPPOConfig(total_steps=240, n_envs=3,
                        rollout=40, hidden=8), progress=False, workers=workers)
        else:
            train_maddpg(cfg, tmp_path / f"w{workers}", MADDPGConfig(
                total_steps=240, n_envs=3, hidden=8, learning_starts=60, batch_size=32),
                progress=False, workers=workers)
        weights.append(torch.load(tmp_path / f"w{workers}" / "final" / "policy.pt",
                                  weights_only=True))
    for key in weights[0]:
        for k in weights[0][key]:
            assert torch.equal(weights[0][key][k], weights[1][key][k])


def test_maddpg_update_gives_the_critic_its_own_loss_gradient_only():
    """One MADDPG update against the same update written out: the critic's gradient is that of
    the critic's loss alone (clipped as in training), with nothing added by the actors' loss, the
    critic stays trainable, and the actors take their loss's gradient through the updated critic
    and one Adam step, bitwise."""
    import copy

    import torch
    import torch.nn.functional as F

    from amot_mj.marl.maddpg import Critic, _update
    from amot_mj.policies.networks import BatchedActors

    n, m, d, size = 3, 2, 6, 64
    hp = MADDPGConfig(hidden=16, batch_size=32)
    torch.manual_seed(0)
    actors, critic = BatchedActors(n, d, hp.hidden), Critic(n, m, 2 * hp.hidden)
    nets = [actors, critic, copy.deepcopy(actors), copy.deepcopy(critic)]
    before = copy.deepcopy(nets)
    opts = [torch.optim.Adam(actors.parameters()), torch.optim.Adam(critic.parameters())]
    r = np.random.default_rng(1)
    buf = {"obs": r.standard_normal((size, n, d)).astype(np.float32),
           "act": r.integers(0, 9, (size, n)), "rew": r.standard_normal(size).astype(np.float32),
           "next": r.standard_normal((size, n, d)).astype(np.float32)}
    torch.manual_seed(3)  # the Gumbel noise of the actors' loss
    _update(buf, size, np.random.default_rng(7), hp, *nets, *opts)

    _, c0, a0_t, c0_t = before  # the same batch and loss on the weights before the update
    i = np.random.default_rng(7).integers(0, size, hp.batch_size)
    o, a = torch.as_tensor(buf["obs"][i]), torch.as_tensor(buf["act"][i])
    with torch.no_grad():
        o2 = torch.as_tensor(buf["next"][i])
        y = torch.as_tensor(buf["rew"][i])[:, None] + hp.gamma * c0_t(
            o2, F.one_hot(a0_t(o2).argmax(-1), 9).float())
    F.mse_loss(c0(o, F.one_hot(a, 9).float()), y).backward()
    torch.nn.utils.clip_grad_norm_(c0.parameters(), 1.0)
    for p, q in zip(critic.parameters(), c0.parameters(), strict=True):
        assert p.requires_grad
        assert torch.equal(p.grad, q.grad)
    assert any(not torch.equal(p, q)
               for p, q in zip(critic.parameters(), c0.parameters(), strict=True))

    # the actors' side: their loss through the updated critic, clipped, one Adam step
    a0, c1 = before[0], copy.deepcopy(critic)
    torch.manual_seed(3)
    logits = a0(o)
    soft = F.gumbel_softmax(logits, tau=hp.temperature, hard=True)
    eye = torch.eye(n)[None, :, :, None]
    joint = eye * soft[:, None] + (1 - eye) * F.one_hot(a, 9).float()[:, None]
    (-c1.each(o, joint).mean() + 1e-3 * (logits ** 2).mean()).backward()
    torch.nn.utils.clip_grad_norm_(a0.parameters(), 1.0)
    torch.optim.Adam(a0.parameters()).step()
    for p, q in zip(actors.parameters(), a0.parameters(), strict=True):
        assert torch.equal(p.grad, q.grad) and torch.equal(p, q)


@pytest.mark.parametrize("bad, says", [
    ({"tau": float("nan")}, "--tau nan must be a number in (0, 1]"),
    ({"tau": float("inf")}, "--tau inf must be a number in (0, 1]"),
    ({"tau": 0.0}, "--tau 0.0 must be a number in (0, 1]"),
    ({"tau": -0.01}, "--tau -0.01 must be a number in (0, 1]"),
    ({"tau": 1.5}, "--tau 1.5 must be a number in (0, 1]"),
    ({"temperature": float("nan")}, "--temperature nan must be a number in (0, 100]"),
    ({"temperature": float("-inf")}, "--temperature -inf must be a number in (0, 100]"),
    ({"temperature": 0.0}, "--temperature 0.0 must be a number in (0, 100]"),
    ({"train_every": 0}, "--train-every 0 must be an integer in 1..100000"),
    ({"train_every": -4}, "--train-every -4 must be an integer in 1..100000"),
    ({"train_every": 2.5}, "--train-every 2.5 must be an integer"),
    ({"train_every": True}, "--train-every True must be an integer"),
    ({"algo": "mappo", "tau": 0.01}, "--tau is a MADDPG setting (MAPPO has no target network)"),
    ({"algo": "mappo", "train_every": 2}, "--train-every is a MADDPG setting"),
    ({"algo": "mappo", "temperature": 2.0}, "--temperature is a MADDPG setting"),
])
def test_maddpg_knobs_refuse_values_out_of_range(bad, says):
    from amot_mj.errors import UsageError
    from amot_mj.train.settings import MARLSettings

    good = MARLSettings(algo="maddpg", tau=0.05, train_every=8, temperature=2.0)
    assert good.check() is good
    with pytest.raises(UsageError) as err:
        MARLSettings(**{"algo": "maddpg", **bad}).check()
    assert says in str(err.value), err.value


def test_maddpg_knobs_on_the_command_line(tmp_path, capsys):
    import re

    from amot_mj.commands import main

    assert main(["train-marl", "--help"]) == 0
    out = capsys.readouterr().out
    for flag, default in (("--tau", "0.01"), ("--train-every", "4"), ("--temperature", "1")):
        entries = re.findall(rf"^  {flag} [A-Z_]+\s.*?(?=^  -)", out, re.M | re.S)
        assert len(entries) == 1, (flag, out)
        text = " ".join(entries[0].split())
        assert len(re.findall(r"\(default", text)) == 1 and f"(default: {default}" in text, text
    for args in (["--tau", "nan"], ["--tau", "0"], ["--train-every", "0"],
                 ["--temperature", "inf"], ["--algo", "mappo", "--tau", "0.01"]):
        assert main(["train-marl", "--algo", "maddpg", *args, "--runs-dir", str(tmp_path)]) == 2
        err = capsys.readouterr().err.strip().splitlines()
        assert len(err) == 1 and err[0].startswith("error: "), err
    assert not any(tmp_path.iterdir())  # refused before anything was written


def test_maddpg_knobs_reach_the_trainer(tmp_path):
    from amot_mj.train.settings import MARLSettings
    from amot_mj.trainers import run_marl

    run_marl(MARLSettings(algo="maddpg", preset="n4m5", runs_dir=str(tmp_path), n_envs=2,
                          hidden=8, total_steps=40, checkpoint_every=40, eval_every=40,
                          eval_episodes=1, progress=False, set=["episode_steps=20"], tau=0.05,
                          train_every=2, temperature=0.5))
    hp = json.loads((tmp_path / "maddpg_n4m5" / "config.json").read_text())["hp"]
    assert (hp["tau"], hp["train_every"], hp["temperature"]) == (0.05, 2, 0.5)
