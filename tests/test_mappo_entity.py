"""The MAPPO generalist: one set of MAPPO weights for any number of cameras and targets.

Its weights at any capacity, its decentralised actor and centralised critic, the masking of
absent cameras (outputs and the PPO update), the team copies over a layout distribution, a tiny
training over layouts that exports a policy playing held-out layouts deterministically, resume,
and the refusals of bad settings and files."""

import json
import shutil

import numpy as np
import pytest
import torch

from amot_mj import seeds
from amot_mj.config import load_config
from amot_mj.envs import MultiCameraEnv
from amot_mj.errors import ConfigError, UsageError
from amot_mj.evaluate import run_episode
from amot_mj.layouts import HELD_OUT_LAYOUTS, check_training_layout, held_out
from amot_mj.marl.mappo import MAPPOConfig, _ppo_update, train_mappo
from amot_mj.marl.mappo_entity import EntityMAPPOAgent, resolve_policy
from amot_mj.policies import make_policy
from amot_mj.policies.io import PolicyLoadError
from amot_mj.policies.pair_attention import ENTITY_DIM

LAYOUTS = {"n": [3, 5], "m": [3, 6], "mounts": "either"}  # n5m6 and n3m4 are never drawn
TINY = {"hidden": 8, "heads": 2, "blocks": 1}


def layout_cfg(episode_steps=20):
    return load_config("n4m5", layout=LAYOUTS, episode_steps=episode_steps)


def grid(rng, n, m, n_cap=None, m_cap=None):
    """A random (n, m) entity grid, every pair present, padded with absent pairs to the
    capacity."""
    out = np.zeros((n_cap or n, m_cap or m, ENTITY_DIM), np.float32)
    out[:n, :m] = rng.normal(size=(n, m, ENTITY_DIM))
    out[:n, :m, -1] = 1.0
    return out


def hp(**kw):
    base = dict(total_steps=120, n_envs=2, rollout=20, epochs=2, minibatches=2,
                checkpoint_every=40, eval_every=40, eval_episodes=1, policy="entity", **TINY)
    return MAPPOConfig(**{**base, **kw})


def test_the_weights_fit_any_capacity_and_padding_changes_nothing():
    torch.manual_seed(0)
    small = EntityMAPPOAgent(3, 4, hidden=16, blocks=1, heads=2)
    big = EntityMAPPOAgent(8, 10, hidden=16, blocks=1, heads=2)
    big.load_state_dict(small.state_dict(), strict=True)  # no weight depends on n or m
    rng = np.random.default_rng(0)
    x = grid(rng, 3, 4)
    padded = grid(np.random.default_rng(0), 3, 4, 8, 10)
    assert np.array_equal(padded[:3, :4], x)
    with torch.no_grad():
        lo, vo = small.logits(torch.as_tensor(x)), small.value(torch.as_tensor(x))
        lb, vb = big.logits(torch.as_tensor(padded)), big.value(torch.as_tensor(padded))
    assert lb.shape == (8, 9) and lo.shape == (3, 9) and vb.shape == vo.shape == ()
    np.testing.assert_allclose(lb[:3].numpy(), lo.numpy(), atol=1e-5)
    np.testing.assert_allclose(vb.numpy(), vo.numpy(), atol=1e-5)
    # a batch of grids of the copies gives each grid's own output
    with torch.no_grad():
        both = big.logits(torch.as_tensor(np.stack([padded, padded])))
    np.testing.assert_allclose(both[1, :3].numpy(), lo.numpy(), atol=1e-5)


def test_the_actor_reads_its_own_row_and_the_critic_the_whole_grid():
    torch.manual_seed(1)
    agent = EntityMAPPOAgent(4, 5, **TINY)
    x = grid(np.random.default_rng(1), 4, 5)
    y = x.copy()
    y[2, :, :-1] += 1.0  # camera 2 sees its targets elsewhere
    with torch.no_grad():
        lx, ly = agent.logits(torch.as_tensor(x)), agent.logits(torch.as_tensor(y))
        vx, vy = agent.value(torch.as_tensor(x)), agent.value(torch.as_tensor(y))
    others = [0, 1, 3]
    np.testing.assert_allclose(ly[others].numpy(), lx[others].numpy(), atol=1e-6)
    assert not torch.allclose(ly[2], lx[2])  # its own action changes (decentralised actor)
    assert not torch.allclose(vy, vx)  # the centralised critic sees every camera


def test_absent_cameras_and_targets_change_no_output():
    torch.manual_seed(2)
    agent = EntityMAPPOAgent(5, 6, **TINY)
    x = grid(np.random.default_rng(2), 3, 4, 5, 6)
    y = x.copy()
    y[3:, :, :-1] = 7.0  # what absent pairs hold (their presence feature is 0) is never read
    y[:, 4:, :-1] = -3.0
    with torch.no_grad():
        lx, ly = agent.logits(torch.as_tensor(x)), agent.logits(torch.as_tensor(y))
        vx, vy = agent.value(torch.as_tensor(x)), agent.value(torch.as_tensor(y))
    assert torch.equal(lx[:3], ly[:3]) and torch.equal(vx, vy)
    assert torch.isfinite(lx).all() and torch.isfinite(vx).all()


def _update(agent_state, b):
    agent = EntityMAPPOAgent(5, 6, **TINY)
    agent.load_state_dict(agent_state)
    opt = torch.optim.Adam(agent.parameters(), lr=1e-2)
    from amot_mj.marl.common import RunningNorm

    _ppo_update(agent, opt, hp(), RunningNorm(), {k: v.copy() for k, v in b.items()},
                torch.Generator().manual_seed(0), torch.device("cpu"))
    return agent.state_dict()


def test_absent_cameras_are_masked_out_of_the_ppo_loss():
    """Two rollouts that differ only in the actions and old log-probabilities of absent cameras
    give the same update; where those cameras are present, the same difference changes it."""
    torch.manual_seed(3)
    state = EntityMAPPOAgent(5, 6, **TINY).state_dict()
    rng = np.random.default_rng(3)
    T, E = 4, 2
    obs = np.stack([[grid(rng, 3, 4, 5, 6) for _ in range(E)] for _ in range(T)])
    present = np.zeros((T, E, 5), bool)
    present[..., :3] = True
    b = {"obs": obs, "state": obs, "present": present,
         "act": rng.integers(0, 9, (T, E, 5)), "logp": rng.normal(-2.2, 0.1, (T, E, 5)).astype(
             np.float32), "rew": rng.random((T, E)).astype(np.float32),
         "done": np.zeros((T, E), np.float32), "val": rng.random((T + 1, E)).astype(np.float32),
         "boot": np.zeros((T, E), np.float32)}
    other = {k: v.copy() for k, v in b.items()}
    other["act"][..., 3:] = (b["act"][..., 3:] + 4) % 9
    other["logp"][..., 3:] -= 1.0
    one, two = _update(state, b), _update(state, other)
    assert all(torch.equal(one[k], two[k]) for k in one)
    assert any(not torch.equal(one[k], state[k]) for k in one)  # it did learn something
    b["present"][:] = True  # the same difference, the cameras present: another update
    other["present"][:] = True
    one, two = _update(state, b), _update(state, other)
    assert any(not torch.equal(one[k], two[k]) for k in one)


def test_team_copies_over_layouts_give_the_entity_grid_of_each_copy():
    from amot_mj.encoding import entity_features
    from amot_mj.marl.team_envs import VecMultiCamera

    cfg = layout_cfg(episode_steps=6)
    check_training_layout(cfg)

    def run(batch):
        vec = VecMultiCamera(cfg, 3, seed=0, batch=batch)
        _, info = vec.reset()
        out, drawn = [info["entities"], info["present"]], set()
        rng = np.random.default_rng(0)
        for _ in range(14):
            _, rew, _, _, info = vec.step(rng.integers(0, 9, (3, vec.n)))
            out += [rew, info["state"], info["entities"], info["present"],
                    info["final_entities"], info["final_present"]]
            for k, e in enumerate(vec.envs):
                drawn.add((e.layout.n, e.layout.m))
                sim = e.sim
                seen = sim.cams_present[:, None] & sim.targets_present[None, :]
                want = entity_features(np.asarray(e.rp)[..., :3], sim.cam_xpos, sim.target_pos,
                                       seen)  # what CoordinatorEnv builds
                assert np.array_equal(info["entities"][k], want)
                assert np.array_equal(info["present"][k], sim.cams_present)
                assert info["entities"][k][..., -1].sum() == e.layout.n * e.layout.m
        return out, drawn, vec

    (a, drawn, vec), (b, _, _) = run(True), run(False)
    assert (vec.n, vec.m) == (5, 6) and a[0].shape == (3, 5, 6, ENTITY_DIM)
    assert all(x.dtype == y.dtype and np.array_equal(x, y) for x, y in zip(a, b, strict=True))
    assert len(drawn) > 1 and not any(held_out(n, m) for n, m in drawn)
    # the episodes that ended hand their last grid over; the others give zeros
    assert any(f.any() for f in a[6::6]) and not all(f.any() for f in a[6::6])


def test_the_actions_of_absent_cameras_are_ignored():
    from amot_mj.marl.team_envs import VecMultiCamera

    cfg = layout_cfg(episode_steps=8)
    out = []
    for fill in (0, 8):
        vec = VecMultiCamera(cfg, 2, seed=1)
        _, info = vec.reset()
        present, rng, trace = info["present"], np.random.default_rng(1), []
        assert not present.all()  # a smaller layout than the capacity
        for _ in range(5):
            act = np.where(present, rng.integers(0, 9, present.shape), fill)
            obs, _, _, _, info = vec.step(act)
            trace.append(obs)
        out.append(np.stack(trace))
    assert np.array_equal(out[0], out[1])


@pytest.fixture(scope="module")
def trained(tmp_path_factory):
    """A tiny MAPPO generalist trained over layouts (n 3-5, m 3-6, either mounts)."""
    run = tmp_path_factory.mktemp("gen") / "run"
    cfg = layout_cfg()
    check_training_layout(cfg)
    res = train_mappo(cfg, run, hp(policy="mlp"), progress=False)  # a layout takes the entity one
    return run, cfg, res


def test_training_over_layouts_learns_and_never_draws_a_held_out_layout(trained):
    run, cfg, res = trained
    assert res["num_timesteps"] == 120 and np.isfinite(res["best_score"])
    saved = json.loads((run / "config.json").read_text())["hp"]
    assert saved["policy"] == "entity" and saved["heads"] == 2
    meta = json.loads((run / "final" / "policy.json").read_text())
    assert meta["policy"] == {"class": "entity", "hidden": 8, "blocks": 1, "heads": 2}
    assert (run / "best" / "policy.pt").is_file() and (run / "validation.csv").is_file()
    torch.manual_seed(0)  # the run's initial weights: its seed, then the agent
    start = EntityMAPPOAgent(5, 6, **TINY).actor.state_dict()
    final = torch.load(run / "final" / "policy.pt", weights_only=True)["actor"]
    assert final.keys() == start.keys()
    assert any(not torch.equal(final[k], start[k]) for k in final)  # it learned
    ckpt = torch.load(run / "checkpoints" / "latest.pt", weights_only=True)
    drawn = set()
    for e in range(int(ckpt["episodes"]) + 2):  # every episode the copies began
        env = MultiCameraEnv(cfg)
        env.reset(seed=seeds.training_seed("mappo", 0, e))
        drawn.add((env.layout.n, env.layout.m))
    assert len(drawn) > 1 and not drawn & set(HELD_OUT_LAYOUTS)


@pytest.mark.parametrize("layout", ["n8m10", "n3m4-random"])
def test_the_exported_generalist_plays_a_held_out_layout_deterministically(trained, layout):
    run, _, _ = trained
    env = MultiCameraEnv(load_config(layout, episode_steps=12))
    policy = make_policy("mappo", env, path=run)
    n = int(layout[1])
    assert "generalist" in repr(policy) and f"n{n}m" in repr(policy)
    assert policy.source["generalist"] and "generalist" in policy.source["text"]

    def trajectory(p):
        steps = []
        metrics = run_episode(env, p, 7, on_step=lambda e, _, actions, *rest: steps.append(
            (actions, np.array(e.rp).copy(), e.sim.setpoints.copy())))
        return steps, metrics

    (a, ma), (b, mb) = trajectory(policy), trajectory(policy)
    assert len(a) == 13 and a[1][0].keys() == set(env.possible_agents)
    assert len({x for step in a[1:] for x in step[0].values()}) > 1  # it does not just stay
    again = make_policy("mappo", env, path=run)  # a second load acts the same
    (c, mc) = trajectory(again)
    assert json.dumps(ma) == json.dumps(mb) == json.dumps(mc)  # NaN where nothing was seen
    for (act_a, rp_a, sp_a), (act_b, rp_b, sp_b), (act_c, _, _) in zip(a, b, c, strict=True):
        assert act_a == act_b == act_c
        assert np.array_equal(rp_a, rp_b) and np.array_equal(sp_a, sp_b)


def test_the_generalist_runs_on_a_layout_distribution_too(trained):
    run, cfg, _ = trained
    env = MultiCameraEnv(cfg.replace(episode_steps=6))
    policy = make_policy("mappo", env, path=run)
    assert "layouts up to n5m6" in repr(policy)
    obs, _ = env.reset(seed=3)
    acts = policy.act(obs)
    assert set(acts) == set(env.agents)  # the present cameras only
    assert run_episode(env, policy, 3) == run_episode(env, policy, 3)


def test_a_resumed_run_equals_the_uninterrupted_one(tmp_path):
    """Episodes of 10 steps and rollouts of 10: every checkpoint falls where each copy's episode
    has just begun, and the resumed run draws those episodes again."""
    cfg = layout_cfg(episode_steps=10)
    args = hp(total_steps=120, rollout=10, checkpoint_every=20, eval_every=40)
    train_mappo(cfg, tmp_path / "a", args, progress=False)
    train_mappo(cfg, tmp_path / "b", args, progress=False, stop_after=60)
    stopped = json.loads((tmp_path / "b" / "checkpoints" / "latest.json").read_text())
    assert stopped["num_timesteps"] == 60
    train_mappo(cfg, tmp_path / "b", args, progress=False, resume=True)
    for f in ("final/policy.pt", "best/policy.pt"):
        a, b = (torch.load(tmp_path / r / f, weights_only=True)["actor"] for r in "ab")
        assert all(torch.equal(a[k], b[k]) for k in a), f
    a, b = (torch.load(tmp_path / r / "checkpoints" / "latest.pt", weights_only=True)
            for r in "ab")
    assert all(torch.equal(a["agent"][k], b["agent"][k]) for k in a["agent"])
    assert a["value_norm"] == b["value_norm"] and a["episodes"] == b["episodes"]
    rows = [[line.split(",")[0::2] for line in (tmp_path / r / "progress.csv").read_text()
             .splitlines()] for r in "ab"]  # steps and returns (wall times differ)
    assert rows[0] == rows[1]
    assert ((tmp_path / "a" / "validation.csv").read_text()
            == (tmp_path / "b" / "validation.csv").read_text())


@pytest.mark.parametrize("kw, says", [
    ({"policy": "transformer"}, "MAPPOConfig.policy = 'transformer' is not one of mlp, entity"),
    ({"policy": "entity", "hidden": 10, "heads": 4}, "MAPPOConfig.hidden = 10 must be a multiple"),
    ({"blocks": 0}, "MAPPOConfig.blocks = 0 must be an integer >= 1"),
    ({"heads": 2.5}, "MAPPOConfig.heads = 2.5 must be an integer >= 1"),
])
def test_bad_policy_values_are_refused(kw, says):
    with pytest.raises(ConfigError, match=says.replace("(", r"\(")):
        MAPPOConfig(**kw)


def test_what_the_entity_policy_refuses_is_named(tmp_path):
    fixed = load_config("n4m5", episode_steps=10)
    with pytest.raises(ConfigError, match="MAPPOConfig.blocks = 2 sets the entity policy"):
        resolve_policy(fixed, MAPPOConfig(blocks=2))
    assert resolve_policy(layout_cfg(), MAPPOConfig(blocks=2)).policy == "entity"
    with pytest.raises(ConfigError, match="workers=0"):
        train_mappo(layout_cfg(), tmp_path / "w", hp(), progress=False, workers=1)
    from amot_mj.marl.maddpg import MADDPGConfig, train_maddpg

    with pytest.raises(ConfigError, match="MADDPG trains one actor per camera"):
        train_maddpg(layout_cfg(), tmp_path / "d", MADDPGConfig(total_steps=100), progress=False)
    assert not any(tmp_path.iterdir())  # refused before a run folder was made
    from amot_mj.train.settings import MARLSettings

    for kw, says in (({"policy": "entity", "workers": 1}, "drop --backend warp and --workers"),
                     ({"policy": "entity", "hidden": 6, "heads": 4}, "--hidden 6 must be a"),
                     ({"algo": "maddpg", "policy": "entity"}, "leave them out for --algo maddpg"),
                     ({"blocks": 0}, "--blocks")):
        with pytest.raises(UsageError, match=says):
            MARLSettings(**kw).check()


def test_train_marl_takes_a_layout_distribution_and_the_entity_options(tmp_path, capsys):
    from amot_mj.commands import main

    args = ["train-marl", "--set", "layout={n: [3, 5], m: [3, 6], mounts: either}", "--set",
            "episode_steps=20", "--hidden", "8", "--heads", "2", "--blocks", "1", "--n-envs", "2",
            "--total-steps", "80", "--eval-every", "40", "--eval-episodes", "1",
            "--checkpoint-every", "40", "--runs-dir", str(tmp_path), "--run-name", "gen",
            "--no-progress"]
    assert main(args) == 0
    meta = json.loads((tmp_path / "gen" / "final" / "policy.json").read_text())
    assert meta["policy"] == {"class": "entity", "hidden": 8, "blocks": 1, "heads": 2}
    assert meta["config"]["layout"]["n"] == [3, 5]
    capsys.readouterr()
    # --blocks on one fixed layout without --policy entity: one line, exit status 2
    assert main(["train-marl", "--blocks", "2", "--runs-dir", str(tmp_path / "x"),
                 "--no-progress"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "add --policy entity" in err[0]
    assert not (tmp_path / "x").exists()


def test_a_corrupt_or_mismatched_policy_file_is_refused(trained, tmp_path):
    run, _, _ = trained
    env = MultiCameraEnv(load_config("n8m10", episode_steps=5))
    folder = tmp_path / "p"
    folder.mkdir()

    def ship(meta=None, weights=None):
        shutil.copy(run / "final" / "policy.pt", folder / "policy.pt")
        m = json.loads((run / "final" / "policy.json").read_text())
        (folder / "policy.json").write_text(json.dumps(meta(m) if meta else m))
        if weights is not None:
            (folder / "policy.pt").write_bytes(weights)

    ship()
    assert "generalist" in repr(make_policy("mappo", env, path=folder))
    ship(lambda m: {**m, "policy": {**m["policy"], "hidden": 16, "heads": 2}})  # other sizes
    with pytest.raises(PolicyLoadError, match="does not fit its own policy.json.*hidden 16"):
        make_policy("mappo", env, path=folder)
    ship(lambda m: {**m, "policy": {**m["policy"], "heads": 3}})
    with pytest.raises(PolicyLoadError, match="not a multiple of policy.heads 3"):
        make_policy("mappo", env, path=folder)
    ship(lambda m: {**m, "policy": {"class": "transformer"}})
    with pytest.raises(PolicyLoadError, match="'policy' must be"):
        make_policy("mappo", env, path=folder)
    ship(lambda m: {**m, "policy": {**m["policy"], "blocks": 10_000}})
    with pytest.raises(PolicyLoadError, match="policy.blocks = 10000 must be an integer in 1..16"):
        make_policy("mappo", env, path=folder)
    ship(weights=b"PK\x03\x04 truncated")
    with pytest.raises(PolicyLoadError, match="corrupt"):
        make_policy("mappo", env, path=folder)
    ship()
    other = MultiCameraEnv(load_config("n8m10", fovx_deg=75.0, episode_steps=5))
    with pytest.raises(PolicyLoadError, match="other optics.*fovx_deg"):
        make_policy("mappo", other, path=folder)


@pytest.mark.parametrize("over", [{"layout": {"n": [3, 8], "m": [3, 10], "mounts": "random"}},
                                  {"layout": {"n": [3, 8], "m": [3, 10]},
                                   "camera_failure_rate": 0.05}])
def test_the_generalist_passes_the_parallel_api_test_on_random_layouts(trained, over):
    from pettingzoo.test import parallel_api_test
    from policy_driven import PolicyDriven

    run, _, _ = trained
    env = MultiCameraEnv(load_config("n4m5", episode_steps=40, **over))
    driven = PolicyDriven(env, make_policy("mappo", env, path=run))
    parallel_api_test(driven, num_cycles=120)
    assert len(driven.chosen) >= 40  # the policy chose every action of at least one episode


def test_the_generalist_clones_the_scripted_rule_over_layouts(tmp_path):
    from amot_mj.train.imitation import collect_scripted_team_steps

    grids: list = []
    obs, _, act, _ = collect_scripted_team_steps(layout_cfg(), 60, 0, 0.95, entities=grids)
    present = np.stack([p for _, p in grids])
    assert len(grids) == 60 and grids[0][0].shape == (5, 6, 7)
    assert (~present).any() and (act[~present] == 4).all()  # absent cameras: STAY, unlearned
    run = tmp_path / "bc"
    res = train_mappo(layout_cfg(), run, hp(total_steps=160, bc_steps=80, bc_epochs=30,
                                            bc_eval_episodes=2), progress=False)
    rec = json.loads((run / "bc.json").read_text())
    assert rec["demonstrations"] == 80 and rec["epochs_run"] >= 2
    assert min(rec["heldout_loss"]) < rec["heldout_loss"][0]  # it learned the teacher
    before = rec["before_rl"]
    assert before["episodes"] == 2 and len(before["clone_per_episode"]) == 2
    assert 0.0 <= before["clone_score"] <= 1.0 and 0.0 < before["teacher_score"] <= 1.0
    assert res["bc_env_steps"] == 80 and res["num_timesteps"] >= 160


def test_the_ppo_knobs_and_a_critic_without_attention_reach_the_run(tmp_path):
    """--rollout, --epochs, --minibatches and --critic-blocks 0 (a Deep Sets critic): recorded
    in the run's hyperparameters and built into its networks."""
    from amot_mj.commands import main

    args = ["train-marl", "--set", "layout={n: [3, 5], m: [3, 6], mounts: either}", "--set",
            "episode_steps=20", "--hidden", "8", "--heads", "2", "--critic-blocks", "0",
            "--rollout", "10", "--epochs", "2", "--minibatches", "1", "--n-envs", "2",
            "--total-steps", "40", "--eval-every", "40", "--eval-episodes", "1",
            "--checkpoint-every", "40",
            "--runs-dir", str(tmp_path), "--run-name", "knobs", "--no-progress"]
    assert main(args) == 0
    rec = json.loads((tmp_path / "knobs" / "config.json").read_text())["hp"]
    assert [rec[k] for k in ("rollout", "epochs", "minibatches", "critic_blocks")] == [10, 2, 1, 0]
    agent = EntityMAPPOAgent(5, 6, 8, 1, 2, critic_blocks=0)
    assert len(agent.critic.encoder.blocks) == 0 and len(agent.actor.encoder.blocks) == 1
    x = torch.as_tensor(grid(np.random.default_rng(0), 4, 5, 5, 6))
    assert torch.isfinite(agent.value(x)).all()
    # left at None, the field is not recorded: entity runs recorded before it still resume
    assert "critic_blocks" not in MAPPOConfig(policy="entity").recorded()
    assert MAPPOConfig(policy="entity", critic_blocks=0).recorded()["critic_blocks"] == 0


def test_the_ppo_knobs_are_refused_where_they_mean_nothing():
    from amot_mj.train.settings import MARLSettings

    for kw, says in (({"algo": "maddpg", "epochs": 2}, "--epochs is a MAPPO setting"),
                     ({"algo": "maddpg", "critic_blocks": 0}, "leave them out for --algo maddpg"),
                     ({"critic_blocks": 17, "policy": "entity"}, "--critic-blocks"),
                     ({"minibatches": 0}, "--minibatches")):
        with pytest.raises(UsageError, match=says):
            MARLSettings(**kw).check()
    with pytest.raises(ConfigError, match="critic_blocks = -1 must be an integer in"):
        MAPPOConfig(policy="entity", critic_blocks=-1)
    with pytest.raises(ConfigError, match="MAPPOConfig.critic_blocks = 0 sets the entity policy"):
        resolve_policy(load_config("n4m5", episode_steps=10), MAPPOConfig(critic_blocks=0))


def test_mappo_takes_the_shipped_generalist_where_no_specialist_was_trained():
    from amot_mj.policies.mappo_entity import EntityMAPPOPolicy
    from amot_mj.policies.marl import MARLPolicy, find_marl_generalist

    env = MultiCameraEnv(load_config("n8m10", episode_steps=5))
    policy = make_policy("mappo", env)
    assert isinstance(policy, EntityMAPPOPolicy)
    assert policy.source["kind"] == "shipped" and "mappo_generalist" in policy.source["file"]
    assert policy.source["training_seed"] == 0 and "generalist" in policy.source["text"]
    assert run_episode(env, policy, seeds.EVAL_SEED_START)["vdm2c"] >= 0.0
    bc = make_policy("mappo_bc", env)  # MAPPO + imitation has its own shipped generalist
    assert isinstance(bc, EntityMAPPOPolicy) and "mappo_bc_generalist" in bc.source["file"]
    # a preset with its own specialist keeps it; a layout distribution takes the generalist
    assert isinstance(make_policy("mappo", MultiCameraEnv(load_config("n4m5"))), MARLPolicy)
    assert isinstance(make_policy("mappo", MultiCameraEnv(layout_cfg())), EntityMAPPOPolicy)
    # other optics: no shipped generalist fits, and the refusal says how to train one
    other = load_config("n8m10", fovx_deg=70.0)
    assert find_marl_generalist("mappo", other) is None
    with pytest.raises(PolicyLoadError, match="no mappo generalist is shipped for these optics"
                                              ".*--preset train-layouts"):
        make_policy("mappo", MultiCameraEnv(other))


def test_shipping_a_mappo_generalist(trained, tmp_path):
    import sys
    from pathlib import Path

    sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "scripts"))
    import ship_policies

    run = trained[0]
    ship_policies.main(["--generalist", str(run), "--dest", str(tmp_path), "--name", "g1"])
    shipped = tmp_path / "mappo_generalist" / "g1"
    assert (shipped / "policy.pt").read_bytes() == (run / "best" / "policy.pt").read_bytes()
    assert json.loads((shipped / "config.json").read_text())["hp"]["seed"] == 0
    record = json.loads((tmp_path / "SHIPPED.json").read_text())["generalists"]
    assert record == {"mappo_generalist/g1": {"run": run.as_posix()}}
    env = MultiCameraEnv(load_config("n3m4", episode_steps=5))
    assert make_policy("mappo", env, path=shipped).source["kind"] == "path"
