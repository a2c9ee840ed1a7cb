"""Layouts by name (``n8m10``, ``n5m6-random``) wherever a preset is taken, and the rules on any
layout: the scripted rule gives a camera every target it is assigned, up to m = 16."""

import json

import numpy as np
import pytest

from amot_mj.commands import evaluate as evaluate_cmd
from amot_mj.config import ALL_PRESETS, PRESET_DIR, from_dict, load_config
from amot_mj.config_files import read_yaml
from amot_mj.errors import ConfigError, UsageError
from amot_mj.evaluate import evaluate
from amot_mj.layouts import HELD_OUT_LAYOUTS, held_out_layouts, perimeter_mounts


def test_a_layout_name_is_the_defaults_with_its_cameras_targets_and_mounts():
    cfg = load_config("n8m10")
    assert (cfg.name, cfg.n_cameras, cfg.n_targets) == ("n8m10", 8, 10)
    assert cfg.mounts == perimeter_mounts(8, cfg.arena_size)
    base = load_config("n4m5").to_dict()  # every other field is the default, as in a preset
    other = {k: v for k, v in cfg.to_dict().items() if k not in ("name", "n_cameras",
                                                                  "n_targets", "mounts")}
    assert other == {k: v for k, v in base.items() if k in other}
    assert load_config("n8m10", episode_steps=7).episode_steps == 7  # overrides apply


def test_a_held_out_layout_name_with_random_mounts_takes_the_held_out_stream():
    layouts = held_out_layouts()
    for n, m in HELD_OUT_LAYOUTS:
        cfg = load_config(f"n{n}m{m}-random")
        assert cfg.mounts == tuple(tuple(p) for p in layouts[f"n{n}m{m}-random"].mounts)
        assert cfg.mounts != perimeter_mounts(n, cfg.arena_size)
    with pytest.raises(ConfigError, match=r"n7m9-random.*held-out layouts only.*use n7m9"):
        load_config("n7m9-random")
    with pytest.raises(ConfigError, match="n_cameras=20 is out of range"):
        load_config("n20m5")


def test_a_shipped_preset_name_still_reads_its_file():
    for name in ALL_PRESETS:
        assert load_config(name) == from_dict({"name": name,
                                               **read_yaml(PRESET_DIR / f"{name}.yaml")})


def test_the_scripted_rule_and_greedy_run_on_n8m10():
    cfg = load_config("n8m10", episode_steps=6)
    for method in ("scripted", "greedy", "fixed"):
        res = evaluate(cfg, method, episodes=1, progress=False)
        assert res["preset"] == "n8m10"
        assert np.isfinite(res["vdm2c"]["mean"])
    assert load_config("n8m10", max_executor_targets=16).max_executor_targets == 16
    with pytest.raises(ConfigError, match="max_executor_targets=17 is out of range"):
        load_config("n8m10", max_executor_targets=17)


def test_evaluate_takes_a_layout_and_refuses_it_beside_a_preset(tmp_path, capsys):
    out = tmp_path / "r.json"
    evaluate_cmd.main(["--layout", "n3m4", "--methods", "scripted", "--episodes", "1",
                       "--episode-steps", "5", "--no-progress", "--out", str(out)])
    rec = json.loads(out.read_text())
    assert rec["preset"] == "n3m4" and rec["config"]["n_cameras"] == 3
    assert "scripted n3m4" in capsys.readouterr().out
    with pytest.raises(UsageError, match="--preset or --layout, not both"):
        evaluate_cmd.main(["--preset", "n6m6", "--layout", "n8m10"])
    with pytest.raises(UsageError, match="not a layout name.*goes to --preset"):
        evaluate_cmd.main(["--layout", "n6m6-occ"])


def test_the_training_distribution_has_a_name_of_its_own():
    """``train-layouts``: the training layouts (n 3-8, m 3-10, either mount rule), a new layout at
    every reset, none of them held out."""
    from amot_mj.envs import MultiCameraEnv
    from amot_mj.layouts import TRAINING_LAYOUTS, TRAINING_NAME, held_out

    cfg = load_config(TRAINING_NAME, episode_steps=5)
    assert cfg.name == "train-layouts" and cfg.layout.mounts == "either"
    assert [list(cfg.layout.n), list(cfg.layout.m)] == [TRAINING_LAYOUTS["n"],
                                                        TRAINING_LAYOUTS["m"]]
    env = MultiCameraEnv(cfg)
    seen = set()
    for seed in range(40):
        env.reset(seed=seed)
        seen.add((int(env.sim.cams_present.sum()), int(env.sim.targets_present.sum())))
    assert len(seen) > 10 and not any(held_out(n, m) for n, m in seen)
