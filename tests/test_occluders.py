"""Static occluders: config, MJCF, line of sight against the segmentation render, the occluder
presets, and nothing changed where there are none."""

from pathlib import Path

import mujoco
import numpy as np
import pytest

from amot_mj import reconstruction as rec
from amot_mj.config import OCCLUDER_PRESETS, from_dict, load_config
from amot_mj.errors import ConfigError
from amot_mj.evaluate import evaluate
from amot_mj.render.recording import load_recording, record_rollout
from amot_mj.render.replay import Replay
from amot_mj.sim import Simulation
from amot_mj.sim.arena import OCCLUDER_GROUP

DATA = Path(__file__).resolve().parent / "data"
BOX = {"kind": "box", "x": 50.0, "y": 50.0, "hx": 5.0, "hy": 5.0, "height": 10.0}


@pytest.mark.parametrize("preset", OCCLUDER_PRESETS)
def test_occluder_presets_load_round_trip_and_build(preset):
    cfg = load_config(preset)
    assert len(cfg.occluders) >= 5
    assert from_dict(cfg.to_dict()) == cfg
    sim = Simulation(cfg)
    for k in range(len(cfg.occluders)):
        g = sim.model.geom(f"occluder{k}")
        assert g.group[0] == OCCLUDER_GROUP and g.contype[0] == 0 and g.conaffinity[0] == 0
    # no target, rig or floor geom is in the occluders' group: they never block a ray
    groups = sim.model.geom_group
    assert set(np.flatnonzero(groups == OCCLUDER_GROUP)) == set(sim.occluder_geom_ids)


@pytest.mark.parametrize("bad,fragment", [
    ([{"kind": "cone", "x": 1, "y": 1}], "box or pillar"),
    ([{**BOX, "hx": -1.0}], "> 0"),
    ([{**BOX, "x": 99.0}], "inside the arena"),
    ([{"kind": "pillar", "x": 5, "y": 5, "radius": 1}], "exactly the keys"),
    ("box", "list of mappings"),
    ([{**BOX, "height": "tall"}], "numbers")])
def test_bad_occluders_are_refused(bad, fragment):
    with pytest.raises(ConfigError, match=fragment):
        load_config("n4m5", occluders=bad)


def test_line_of_sight_agrees_with_the_segmentation_render():
    """Where a target is in a camera's frustum and range, the pixel at its projected centre
    shows the target when the line of sight is clear and an occluder when it is blocked."""
    from amot_mj.drawing.offscreen import make_renderer, scene_option

    cfg = load_config("n4m5-occ")
    sim = Simulation(cfg)
    renderer = make_renderer(sim.model, cfg.render_height, cfg.render_width)
    occluders, seen = set(sim.occluder_geom_ids.tolist()), {True: 0, False: 0}
    renderer.enable_segmentation_rendering()
    try:
        for trial in range(16):
            r = np.random.default_rng(trial)
            sim.reset(r, init="random" if trial % 2 else "home")
            g = sim.observe()
            los = sim.line_of_sight()
            P = rec.projection_matrices(cfg, sim.cam_xpos, sim.cam_xmat)
            uv = rec.project(P, sim.target_pos)
            for i in range(sim.n):
                renderer.update_scene(sim.data, camera=int(sim.cam_ids[i]),
                                      scene_option=scene_option())
                seg = renderer.render()
                for j in range(sim.m):
                    u, v = uv[i, j]
                    in_view = (np.abs(g.yaw[i, j]) < cfg.half_fov[0] - 0.02
                               and np.abs(g.pitch[i, j]) < cfg.half_fov[1] - 0.02)
                    if not in_view or not (0 <= u < cfg.render_width and 0 <= v < cfg.render_height):
                        continue
                    obj_id, obj_type = seg[int(v), int(u)]
                    if obj_type != mujoco.mjtObj.mjOBJ_GEOM:
                        continue
                    patch = seg[max(int(v) - 2, 0):int(v) + 3, max(int(u) - 2, 0):int(u) + 3, 0]
                    if np.any(patch != obj_id):
                        continue  # the centre lies on a silhouette edge: a grazing ray
                    others = set(sim.target_geom_ids.tolist()) - {int(sim.target_geom_ids[j])}
                    if obj_id in others:
                        continue  # another target stands in front: not an occluder question
                    if los[i, j]:
                        assert obj_id == sim.target_geom_ids[j], (trial, i, j, obj_id)
                    else:
                        assert obj_id in occluders, (trial, i, j, obj_id)
                    seen[bool(los[i, j])] += 1
    finally:
        renderer.disable_segmentation_rendering()
        renderer.close()
    assert seen[True] >= 20 and seen[False] >= 5, seen


def test_coverage_needs_line_of_sight_and_the_oracle_respects_it():
    cfg = load_config("n4m5-occ")
    sim = Simulation(cfg)
    blocked = 0
    for trial in range(10):
        sim.reset(np.random.default_rng(trial), init="home")
        g, los = sim.observe(), sim.line_of_sight()
        assert not np.any(g.covered & ~los)
        plain = Simulation(cfg.replace(occluders=()))
        plain.reset(np.random.default_rng(trial), init="home")
        assert np.array_equal(g.covered, plain.observe().covered & los)
        blocked += int((plain.observe().covered & ~los).sum())
    assert blocked > 0  # the layout really hides targets from some cameras
    ev = {m: evaluate(load_config("n4m5-occ", episode_steps=40), m, 2, progress=False,
                      split="validation") for m in ("greedy", "oracle")}
    assert ev["oracle"]["vdm2c"]["mean"] >= ev["greedy"]["vdm2c"]["mean"]
    plain = evaluate(load_config("n4m5", episode_steps=40), "oracle", 2, progress=False,
                     split="validation")
    assert ev["oracle"]["vdm2c"]["mean"] < plain["vdm2c"]["mean"]  # occluders cost coverage


def test_occluder_recordings_replay_exactly(tmp_path):
    rollout = record_rollout(load_config("n6m6-occ", episode_steps=30), "greedy", 3)
    replay = Replay.from_file(rollout.save(tmp_path / "occ.npz"))
    assert replay.check() == []


@pytest.mark.parametrize("method", ["hrl", "mappo"])
def test_without_occluders_nothing_changed(method):
    """Recordings made before occluders existed (the then shipped policies, n6m6, 60 steps): the same
    seed gives the same trajectory, coverage and metrics now, and the replay check passes."""
    path = DATA / f"{method}_n6m6_before_occluders.npz"
    before = load_recording(path)
    # the policies shipped when the recordings were made, kept beside them
    policy = DATA / "policies_before_occluders" / f"{method}_n6m6"
    now = record_rollout(load_config("n6m6", episode_steps=60), method, int(before.seed),
                         path=policy)
    for key in ("qpos", "mocap_pos", "actions", "coverage_matrix"):  # the trajectory: exact
        assert np.array_equal(getattr(now, key), getattr(before, key)), key
    for key in ("vdm2c", "m2c", "coverage"):  # the metrics, to the last bits numpy's trig keeps
        np.testing.assert_allclose(getattr(now, key), getattr(before, key), rtol=0, atol=1e-12,
                                   err_msg=key)
    assert Replay.from_file(path).check() == []
