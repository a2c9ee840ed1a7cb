"""3D reconstruction (amot_mj/reconstruction.py): camera matrices from MuJoCo, detections,
triangulation, and the reconstruction error in MultiCameraEnv's infos."""

import math

import numpy as np
import pytest

from amot_mj import reconstruction as rec
from amot_mj.config import load_config
from amot_mj.envs import MultiCameraEnv
from amot_mj.sim import Simulation


def look_at(cam: np.ndarray, target: np.ndarray) -> np.ndarray:
    """A MuJoCo camera frame (columns x right, y up, z backward) at ``cam`` looking at target."""
    back = (cam - target) / np.linalg.norm(cam - target)
    right = np.cross([0.0, 0.0, 1.0], back)
    right /= np.linalg.norm(right)
    up = np.cross(back, right)
    return np.column_stack([right, up, back])


def test_optical_axis_projects_to_the_image_centre():
    cfg = load_config("n4m5")
    sim = Simulation(cfg)
    sim.reset(np.random.default_rng(0), init="random")
    P = rec.projection_matrices(cfg, sim.cam_xpos, sim.cam_xmat)
    for i in range(sim.n):
        axis = -np.asarray(sim.cam_xmat[i]).reshape(3, 3)[:, 2]
        uv = rec.project(P[i:i + 1], (sim.cam_xpos[i] + 30 * axis)[None])[0, 0]
        assert np.allclose(uv, [cfg.render_width / 2, cfg.render_height / 2], atol=1e-9)
        # a point up and to the right of the axis lands up (smaller v) and right (larger u)
        frame = np.asarray(sim.cam_xmat[i]).reshape(3, 3)
        p = sim.cam_xpos[i] + 30 * axis + 2 * frame[:, 0] + 1 * frame[:, 1]
        u, v = rec.project(P[i:i + 1], p[None])[0, 0]
        assert u > cfg.render_width / 2 and v < cfg.render_height / 2


@pytest.mark.parametrize("preset", ["n4m7", "n6m6"])
def test_noise_free_detections_reconstruct_to_a_micrometre(preset):
    cfg = load_config(preset)
    sim = Simulation(cfg)
    two = many = 0
    for trial in range(30):
        rng = np.random.default_rng(trial)
        if trial % 2:
            sim.reset(rng, init="random")
        else:  # every camera at home, targets near the centre: seen by three or more
            sim.reset(rng, init="home", target_xy=rng.uniform(40, 60, (cfg.n_targets, 2)))
        g = sim.observe()
        errs = rec.measure(cfg, sim.cam_xpos, sim.cam_xmat, sim.target_pos, g.covered, None,
                           noise_px=0.0)
        count = g.covered.sum(axis=0)
        assert np.all(np.isnan(errs[count < 2]))
        assert np.all(errs[count >= 2] < 1e-6), errs
        two += int((count == 2).sum())
        many += int((count >= 3).sum())
        # the batched solution equals the per-target one (cv2 for two views, DLT beyond)
        P = rec.projection_matrices(cfg, sim.cam_xpos, sim.cam_xmat)
        uv = rec.detect_projection(P, sim.target_pos, g.covered, 2.0, np.random.default_rng(1))
        batched = rec.reconstruct(P, uv)
        for j in np.flatnonzero(count >= 2):
            views = np.flatnonzero(g.covered[:, j])
            assert np.allclose(batched[j], rec.triangulate(P[views], uv[views, j]), atol=1e-6)
    assert two > 5 and many > 5, (two, many)  # both paths were exercised


def two_camera_rmse(angle_deg: float, noise_px: float, trials: int = 400, dist: float = 60.0):
    cfg = load_config("n4m5")
    target = np.array([50.0, 50.0, 0.9])
    cams, frames = [], []
    for sign in (-1, 1):
        a = math.radians(angle_deg / 2) * sign
        c = target + dist * np.array([math.sin(a), -math.cos(a), 0.0]) + [0, 0, 30.0]
        cams.append(c)
        frames.append(look_at(c, target).reshape(-1))
    P = rec.projection_matrices(cfg, np.array(cams), np.array(frames))
    rng = np.random.default_rng(0)
    errs = []
    for _ in range(trials):
        uv = rec.detect_projection(P, target[None], np.ones((2, 1), bool), noise_px, rng)
        errs.append(rec.errors(rec.reconstruct(P, uv), target[None])[0])
    return float(np.sqrt(np.mean(np.square(errs))))


def test_error_grows_with_noise_and_shrinks_toward_ninety_degrees():
    """The reason the metric weighs the triangulation angle, measured."""
    by_noise = [two_camera_rmse(60, s) for s in (0.25, 1.0, 4.0)]
    assert by_noise[0] < by_noise[1] < by_noise[2], by_noise
    assert 3.0 < by_noise[2] / by_noise[1] < 5.5  # linear in the noise
    by_angle = [two_camera_rmse(a, 1.0) for a in (15, 30, 60, 90)]
    assert all(x > y for x, y in zip(by_angle[:-1], by_angle[1:], strict=True)), by_angle
    assert by_angle[0] > 2.5 * by_angle[-1]


def test_summary_counts_unreconstructed_targets_as_failures():
    e = np.array([[0.1, np.nan, 0.6], [0.3, 0.2, np.nan]])
    s = rec.summarise(e)
    assert s["within"] == pytest.approx(3 / 6)
    assert s["reconstructed"] == pytest.approx(4 / 6)
    assert s["rmse"] == pytest.approx(math.sqrt((0.01 + 0.36 + 0.09 + 0.04) / 4))
    assert s["median_error"] == pytest.approx(0.25)
    assert math.isnan(rec.summarise(np.full(3, np.nan))["rmse"])
    # the environment's report: finite errors beside a mask, summarised to the same numbers
    finite, ok = rec.as_reported(e)
    assert np.isfinite(finite).all() and ok.dtype == bool and ok.sum() == 4
    assert rec.summarise(finite, ok) == s
    with pytest.raises(ValueError, match="entries"):
        rec.summarise(finite, ok[:1])


def rollout(cfg, seed=7, steps=30):
    env = MultiCameraEnv(cfg)
    obs, info = env.reset(seed=seed)
    rng = np.random.default_rng(0)
    rps, errs = [env.rp.copy()], [info["cam0"].get("reconstruction_error")]
    for _ in range(steps):
        obs, _, _, _, info = env.step({a: int(rng.integers(9)) for a in env.agents})
        rps.append(env.rp.copy())
        errs.append(info["cam0"].get("reconstruction_error"))
    return np.array(rps), errs


def test_same_seed_same_errors_and_noise_never_moves_the_world():
    cfg = load_config("n4m5")
    rp1, e1 = rollout(cfg)
    rp2, e2 = rollout(cfg)
    assert np.array_equal(rp1, rp2)
    assert all(np.array_equal(a, b, equal_nan=True) for a, b in zip(e1, e2, strict=True))
    rp3, e3 = rollout(cfg, seed=8)
    assert not all(np.array_equal(a, b, equal_nan=True) for a, b in zip(e1, e3, strict=True))
    for other in (cfg.replace(detector_noise_px=0.0), cfg.replace(detector="none"),
                  cfg.replace(detector_noise_px=5.0)):
        rp, e = rollout(other)
        assert np.array_equal(rp, rp1)  # the trajectory does not depend on the detector
    _, e0 = rollout(cfg.replace(detector_noise_px=0.0))
    assert np.nanmax(np.concatenate(e0)) < 1e-6
    _, en = rollout(cfg.replace(detector="none"))
    assert all(x is None for x in en)
    # each agent's info carries the same (m,) read-only array
    env = MultiCameraEnv(cfg)
    env.reset(seed=0)
    _, _, _, _, info = env.step(dict.fromkeys(env.agents, 4))
    e, ok = info["cam1"]["reconstruction_error"], info["cam1"]["reconstructed"]
    assert e.shape == ok.shape == (cfg.n_targets,) and not e.flags.writeable
    assert not ok.flags.writeable and ok.dtype == bool
    # finite everywhere (0.0 where not reconstructed): two seeded resets give equal infos
    assert np.isfinite(e).all() and np.all(e[~ok] == 0.0)
    assert np.array_equal(ok, info["cam1"]["coverage_matrix"].sum(axis=0) >= 2)


def test_render_detector_agrees_with_projection():
    """At zero noise the segmentation centroid and the projected centre agree to within the
    pixel quantisation (and the capsule's perspective), and both reconstruct the target."""
    from amot_mj.drawing.offscreen import make_renderer, scene_option

    cfg = load_config("n4m7")
    sim = Simulation(cfg)
    renderer = make_renderer(sim.model, cfg.render_height, cfg.render_width)
    try:
        gaps, n = [], 0
        for trial in range(6):
            sim.reset(np.random.default_rng(trial), init="random")
            g = sim.observe()
            P = rec.projection_matrices(cfg, sim.cam_xpos, sim.cam_xmat)
            proj = rec.detect_projection(P, sim.target_pos, g.covered, 0.0, None)
            seen = rec.detect_render(renderer, sim.data, [int(c) for c in sim.cam_ids],
                                     sim.target_geom_ids, g.covered, scene_option())
            both = np.isfinite(seen).all(-1) & g.covered
            errs = rec.errors(rec.reconstruct(P, seen), sim.target_pos)
            ok = np.isfinite(errs)
            assert np.all(errs[ok] < 0.5), errs
            # whole and alone in the image: 30 px inside the border, 40 px from other targets
            # (a capsule cut by the border or overlapping another has a shifted centroid)
            allp = rec.project(P, sim.target_pos)
            inside = ((allp[..., 0] > 30) & (allp[..., 0] < cfg.render_width - 30)
                      & (allp[..., 1] > 30) & (allp[..., 1] < cfg.render_height - 30))
            dist = np.linalg.norm(allp[:, :, None] - allp[:, None], axis=-1)
            np.einsum("ijj->ij", dist)[:] = np.inf
            alone = dist.min(axis=-1) > 40
            clean = both & inside & alone
            gaps += list(np.linalg.norm(seen[clean] - proj[clean], axis=-1))
            n += int(clean.sum())
    finally:
        renderer.close()
    assert n >= 10, n
    assert np.max(gaps) < 1.0, (np.median(gaps), np.max(gaps))


def test_evaluate_reports_reconstruction_metrics_for_every_method():
    from amot_mj.evaluate import evaluate, format_result

    cfg = load_config("n4m5", episode_steps=30)
    for method in ("greedy", "oracle", "hrl"):
        r = evaluate(cfg, method, 2, progress=False, split="validation")
        for k in ("rmse", "median_error", "within"):
            assert len(r["per_episode"][k]) == 2 and np.isfinite(r[k]["mean"]), (method, k)
        assert 0.0 < r["rmse"]["mean"] < 1.0  # metres, at 1 px of noise
        assert r["within"]["mean"] <= r["m2c"]["mean"] + 1e-9  # reconstructed needs 2 cameras
        assert "RMSE" in format_result(r)
    # the Oracle senses from its best poses: it reconstructs at least as often as Greedy
    g = evaluate(cfg, "greedy", 2, progress=False, split="validation")
    o = evaluate(cfg, "oracle", 2, progress=False, split="validation")
    assert o["within"]["mean"] > g["within"]["mean"]
    off = evaluate(cfg.replace(detector="none"), "greedy", 2, progress=False, split="validation")
    assert "rmse" not in off and off["vdm2c"] == g["vdm2c"]


def test_bad_detector_settings_are_refused():
    from amot_mj.errors import ConfigError

    with pytest.raises(ConfigError, match="detector"):
        load_config("n4m5", detector="sift")
    with pytest.raises(ConfigError, match="detector_noise_px"):
        load_config("n4m5", detector_noise_px=-1.0)


def test_runs_saved_before_a_new_config_field_still_resume(tmp_path):
    """A config field added later, at its default, does not block resuming an older run."""
    import json

    from amot_mj.runtime.run_folders import RunMismatchError, prepare_run

    cfg = load_config("n4m5").to_dict()
    old = {k: v for k, v in cfg.items() if k not in ("detector", "detector_noise_px")}
    (tmp_path / "run").mkdir()
    (tmp_path / "run" / "config.json").write_text(json.dumps({"config": old, "seed": 0}))
    assert prepare_run(tmp_path / "run", {"config": cfg, "seed": 0}, resume=True) is None
    changed = {**cfg, "detector_noise_px": 3.0}  # not the default: that is another run
    with pytest.raises(RunMismatchError, match="detector_noise_px"):
        prepare_run(tmp_path / "run", {"config": changed, "seed": 0}, resume=True)


def test_metric_registry_drives_the_summary_line_and_the_scatter(tmp_path):
    from amot_mj.evaluate import format_result
    from amot_mj.metrics import REGISTRY, reported
    from amot_mj.report import figure_vdm2c_rmse

    assert set(reported(load_config("n4m5"))) == set(REGISTRY)
    assert "rmse" not in reported(load_config("n4m5", detector="none"))
    r = {"method": "greedy", "preset": "n4m5", "episodes": 2, "wall_s": 0.1,
         **{k: {"mean": 0.5, "std": 0.1} for k in REGISTRY}}
    line = format_result(r)
    assert all(m.label in line for m in REGISTRY.values())
    out = figure_vdm2c_rmse([r, {**r, "preset": "n6m6"}, {**r, "method": "oracle"}],
                            tmp_path / "f.png")
    assert out.stat().st_size > 1000
    with pytest.raises(ValueError, match="RMSE"):
        figure_vdm2c_rmse([{k: v for k, v in r.items() if k != "rmse"}], tmp_path / "g.png")
