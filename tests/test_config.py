import dataclasses

import pytest

import amot_mj
from amot_mj.config import TABLE1_PRESETS, Config, from_json, load_config
from amot_mj.layouts import perimeter_mounts


@pytest.mark.parametrize("preset", TABLE1_PRESETS)
def test_presets_load(preset):
    cfg = load_config(preset)
    assert cfg.name == preset
    assert cfg.n_cameras == int(preset[1]) and cfg.n_targets == int(preset[3])
    assert len(cfg.mounts) == cfg.n_cameras
    assert from_json(cfg.to_json()) == cfg


def test_overrides_and_yaml_path(tmp_path):
    cfg = amot_mj.load_config("n4m5", episode_steps=100)
    assert cfg.episode_steps == 100
    p = tmp_path / "mine.yaml"
    p.write_text("n_cameras: 3\nn_targets: 2\nmounts: [[0, 50], [100, 50], [50, 100]]\n")
    cfg = load_config(p)
    assert cfg.name == "mine" and cfg.mounts == ((0.0, 50.0), (100.0, 50.0), (50.0, 100.0))


def test_perimeter_rule():
    assert perimeter_mounts(4, 100.0) == ((50.0, 0.0), (100.0, 50.0), (50.0, 100.0), (0.0, 50.0))
    m6 = perimeter_mounts(6, 100.0)
    assert m6[1] == (100.0, 0.0) and m6[4] == (0.0, 100.0)


@pytest.mark.parametrize("field,value,fragment", [
    ("n_cameras", 1, "n_cameras=1"),
    ("n_targets", 0, "n_targets=0"),
    ("fovy_deg", 200.0, "fovy_deg=200.0"),
    ("max_range", -1.0, "max_range=-1.0"),
    ("episode_steps", 2.5, "episode_steps=2.5"),
    ("timestep", float("nan"), "timestep=nan"),
    ("substeps", "ten", "substeps='ten'"),
    ("range_metric", "manhattan", "range_metric='manhattan'"),
    ("pan_range_deg", (10.0, -10.0), "pan_range_deg"),
    ("tilt_range_deg", (-83.0, -15.0), "multiples of step_deg"),
    ("mounts", ((0.0, 0.0),), "mounts has 1 entries"),
    ("mounts", ((0.0, 0.0), (200.0, 0.0), (0, 1), (1, 0)), "outside the arena"),
    ("waypoint_margin", 60.0, "waypoint_margin"),
    ("beta", True, "beta=True"),
])
def test_bad_values_raise(field, value, fragment):
    with pytest.raises(ValueError, match=fragment.replace("(", r"\(").replace(")", r"\)")):
        load_config("n4m5", **{field: value})


def test_unknown_field_and_preset():
    with pytest.raises(ValueError, match="unknown config field"):
        load_config("n4m5", n_camera=3)
    with pytest.raises(ValueError, match="unknown preset") as err:
        load_config("n9q9")
    assert all(p in str(err.value) for p in amot_mj.ALL_PRESETS)  # the error names every preset


def test_preset_lists():
    assert amot_mj.ALL_PRESETS == amot_mj.TABLE1_PRESETS + amot_mj.OCCLUDER_PRESETS
    assert len(amot_mj.TABLE1_PRESETS) == 5 and not hasattr(amot_mj, "PRESETS")
    assert {load_config(p).name for p in amot_mj.ALL_PRESETS} == set(amot_mj.ALL_PRESETS)


def test_frozen():
    cfg = Config()
    with pytest.raises(dataclasses.FrozenInstanceError):
        cfg.n_cameras = 3  # type: ignore[misc]


def test_perimeter_mounts_stay_on_the_arena_after_rounding():
    """Found by the fuzz test: rounding a mount to 9 decimals pushed it off a 10.92... arena."""
    for size in (10.920124584639467, 13.3333333333, 77.7777777777):
        cfg = load_config("n4m5", arena_size=size)
        assert all(0.0 <= v <= size for xy in cfg.mounts for v in xy), cfg.mounts


@pytest.mark.parametrize("preset, error, match", [
    ("missing.yaml", "ConfigError", "config file 'missing.yaml' does not exist"),
    ("no/such/dir/x.yml", "ConfigError", "does not exist"),
    ("x" * 100_000, "ConfigError", "100000 characters long"),
    (5, "UsageError", "preset must be a str.*got int"),
    (["n4m5"], "UsageError", "got list"),
])
def test_load_config_names_a_missing_file_or_a_wrong_type(preset, error, match):
    from amot_mj import errors

    with pytest.raises(getattr(errors, error), match=match) as info:
        load_config(preset)
    assert len(str(info.value)) < 400  # one readable line, never the whole input


def test_load_config_refuses_a_folder(tmp_path):
    from amot_mj.errors import ConfigError

    with pytest.raises(ConfigError, match="is a folder"):
        load_config(str(tmp_path) + "/")
