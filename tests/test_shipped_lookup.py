"""Shipped policies are found by what they were trained for, not by the config's name."""

import subprocess
import sys
from pathlib import Path

import pytest

from amot_mj import MultiCameraEnv, load_config, make_policy
from amot_mj.assets import assets_dir
from amot_mj.policies.io import PolicyLoadError
from amot_mj.policies.shipped import differences, find_shipped

ROOT = Path(__file__).resolve().parents[1]


def _yaml(tmp_path, name, text):
    path = tmp_path / f"{name}.yaml"
    path.write_text(text)
    return path


def test_a_user_yaml_differing_only_in_detector_noise_evaluates_the_shipped_hierarchy(
        tmp_path, capsys):
    cfg = load_config(_yaml(tmp_path, "my_n4m5_noisy", "n_cameras: 4\nn_targets: 5\n"
                                                       "detector_noise_px: 3.0\n"),
                      episode_steps=20)
    assert cfg.name == "my_n4m5_noisy" and cfg.detector_noise_px == 3.0
    assert find_shipped("hrl", cfg) == assets_dir() / "policies" / "hrl" / "n4m5"
    assert "shipped for n4m5" in capsys.readouterr().err  # it says which
    env = MultiCameraEnv(cfg)
    for method in ("hrl", "mappo", "maddpg"):
        policy = make_policy(method, env)
        obs, _ = env.reset(seed=1_000_000)
        policy.reset(seed=1_000_000)
        while env.agents:
            obs, _, _, _, infos = env.step(policy.act(obs))
        assert infos["cam0"]["t"] == 20
    # the same trajectory as the n4m5 preset's own shipped hierarchy with this config's noise
    ref = MultiCameraEnv(load_config("n4m5", episode_steps=20, detector_noise_px=3.0))
    pa, pb = make_policy("hrl", env), make_policy("hrl", ref)
    oa, _ = env.reset(seed=1_000_001)
    ob, _ = ref.reset(seed=1_000_001)
    pa.reset(seed=1_000_001)
    pb.reset(seed=1_000_001)
    while env.agents:
        aa, ab = pa.act(oa), pb.act(ob)
        assert aa == ab
        oa, *_ = env.step(aa)
        ob, *_ = ref.step(ab)


def test_the_preset_itself_finds_its_namesake_silently(capsys):
    for preset in ("n4m5", "n6m6", "n4m5-occ"):
        assert find_shipped("hrl", load_config(preset)).name == preset
        assert find_shipped("mappo", load_config(preset)).name == preset
    assert capsys.readouterr().err == ""


@pytest.mark.parametrize("text, field", [
    ("n_cameras: 5\nn_targets: 5\n", "n_cameras"),
    ("n_cameras: 4\nn_targets: 5\nmounts: [[40, 0], [100, 50], [50, 100], [0, 50]]\n", "mounts"),
    ("n_cameras: 4\nn_targets: 5\nfovx_deg: 50.0\n", "fovx_deg"),
    ("n_cameras: 4\nn_targets: 5\npan_range_deg: [-60.0, 60.0]\n", "pan_range_deg"),
])
def test_a_config_no_shipped_policy_fits_is_refused_naming_the_field(tmp_path, text, field):
    from amot_mj.policies.generalist import EntityHierarchical

    cfg = load_config(_yaml(tmp_path, "mine", text))
    for method in ("hrl", "mappo", "maddpg"):
        with pytest.raises(PolicyLoadError, match=rf"differs in .*{field} \(saved"):
            find_shipped(method, cfg)
    if field in ("n_cameras", "mounts"):  # another layout, the same optics: the generalist
        assert isinstance(make_policy("hrl", MultiCameraEnv(cfg)), EntityHierarchical)
    else:  # other optics: no specialist and no generalist fits
        with pytest.raises(PolicyLoadError, match=field):
            make_policy("hrl", MultiCameraEnv(cfg))


def test_differences_ignore_what_does_not_change_a_policy():
    base = load_config("n4m5").to_dict()
    noisy = load_config("n4m5", detector_noise_px=5.0, episode_steps=40, target_speed=0.5)
    assert differences(base, noisy) == {}
    assert set(differences(base, load_config("n4m5-occ"))) == {"occluders"}
    old = {k: v for k, v in base.items() if k != "occluders"}  # saved before occluders existed
    assert differences(old, load_config("n4m5")) == {}


def test_the_evaluate_script_refuses_in_one_line_naming_the_field(tmp_path):
    path = _yaml(tmp_path, "my_fov", "n_cameras: 4\nn_targets: 5\nfovx_deg: 50.0\n")
    out = subprocess.run([sys.executable, str(ROOT / "scripts" / "evaluate.py"), "--preset",
                          str(path), "--methods", "hrl", "--episodes", "1", "--no-progress"],
                         capture_output=True, text=True, timeout=300)
    assert out.returncode == 2
    lines = out.stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("error: ") and "fovx_deg" in lines[0]
