"""The layout split: the held-out layouts (n5m6, n8m10, n3m4) are never drawn by a layout
distribution and never trained on; every other layout of the training distribution is drawn."""

import numpy as np
import pytest

from amot_mj.config import TABLE1_PRESETS, load_config
from amot_mj.errors import ConfigError
from amot_mj.layouts import (
    HELD_OUT_LAYOUTS,
    TRAINING_LAYOUTS,
    check_training_layout,
    held_out,
    held_out_layouts,
    layout_spec,
    sample_layout,
)


def test_no_distribution_draws_a_held_out_layout_and_every_other_one_is_drawn():
    for mounts in ("perimeter", "random"):
        spec = layout_spec({**TRAINING_LAYOUTS, "mounts": mounts}, 100.0)
        rng = np.random.default_rng(0)
        drawn = {(lay.n, lay.m) for lay in (sample_layout(spec, rng, 100.0) for _ in range(3000))}
        assert not drawn & set(HELD_OUT_LAYOUTS)
        assert drawn == {(n, m) for n in range(3, 9) for m in range(3, 11)} - set(HELD_OUT_LAYOUTS)
    with pytest.raises(ConfigError, match="held-out"):  # a distribution of held-out layouts only
        layout_spec({"n": [5, 5], "m": [6, 6]}, 100.0)


def test_the_table1_presets_are_training_layouts_and_the_held_out_ones_are_not():
    for name in TABLE1_PRESETS:
        cfg = load_config(name)
        assert not held_out(cfg.n_cameras, cfg.n_targets)
        assert TRAINING_LAYOUTS["n"][0] <= cfg.n_cameras <= TRAINING_LAYOUTS["n"][1]
        assert TRAINING_LAYOUTS["m"][0] <= cfg.n_targets <= TRAINING_LAYOUTS["m"][1]
        check_training_layout(cfg)
    assert set(HELD_OUT_LAYOUTS) == {(5, 6), (8, 10), (3, 4)}


@pytest.mark.parametrize("n,m", HELD_OUT_LAYOUTS)
def test_every_trainer_refuses_a_held_out_layout(n, m, tmp_path):
    """The trainers' one entry (`amot_mj.trainers.run`, which the commands and the sweeps call)
    refuses before anything trains or a run folder is made."""
    from amot_mj.train.settings import SETTINGS
    from amot_mj.trainers import run

    sets = [f"n_cameras={n}", f"n_targets={m}"]
    for trainer, extra in (("train_executor", {"k": [1]}),
                           ("train_coordinator",
                            {"executors": "assets/policies/executors_table1/seed0"}),
                           ("train_marl", {})):
        fields = {f for f in SETTINGS[trainer].__dataclass_fields__}
        kw = {"runs_dir": str(tmp_path), "set": sets, **extra}
        settings = SETTINGS[trainer](**{k: v for k, v in kw.items() if k in fields})
        with pytest.raises(ConfigError, match="held-out layout"):
            run(trainer.removeprefix("train_"), settings)
    assert not any(tmp_path.iterdir())  # no run folder was made


def test_the_six_held_out_layouts_are_fixed_and_their_mounts_come_from_their_own_stream():
    from amot_mj import seeds

    a, b = held_out_layouts(), held_out_layouts()
    assert a == b and len(a) == 6
    assert {(lay.n, lay.m) for lay in a.values()} == set(HELD_OUT_LAYOUTS)
    for name, lay in a.items():
        assert len(lay.mounts) == lay.n
        if name.endswith("-random"):
            assert lay.mounts != a[name.removesuffix("-random")].mounts
    assert "layout_mounts" not in seeds.SPLITS  # no episode reads the mount stream
    r = seeds.LAYOUT_MOUNTS
    for other in seeds.RANGES:
        if other is not r:
            assert r.stop <= other.start or other.stop <= r.start, other.name


def test_either_mounts_draw_both_rules_and_never_a_held_out_layout():
    spec = layout_spec({**TRAINING_LAYOUTS, "mounts": "either"}, 100.0)
    rng = np.random.default_rng(5)
    from amot_mj.layouts import perimeter_mounts

    draws = [sample_layout(spec, rng, 100.0) for _ in range(400)]
    on_rule = [lay.mounts == perimeter_mounts(lay.n, 100.0) for lay in draws]
    assert 0.4 < np.mean(on_rule) < 0.6  # about half by the perimeter rule
    assert not {(lay.n, lay.m) for lay in draws} & set(HELD_OUT_LAYOUTS)


def test_the_development_layouts_are_training_layouts_and_none_is_held_out():
    from amot_mj.layouts import DEVELOPMENT_LAYOUTS

    for n, m in DEVELOPMENT_LAYOUTS:
        assert not held_out(n, m)
        assert TRAINING_LAYOUTS["n"][0] <= n <= TRAINING_LAYOUTS["n"][1]
        assert TRAINING_LAYOUTS["m"][0] <= m <= TRAINING_LAYOUTS["m"][1]
        check_training_layout(load_config(f"n{n}m{m}"))
    assert not set(DEVELOPMENT_LAYOUTS) & {(load_config(p).n_cameras, load_config(p).n_targets)
                                           for p in TABLE1_PRESETS}


def test_each_layout_lies_in_one_part_of_the_split():
    from amot_mj.layouts import DEVELOPMENT_LAYOUTS, layout_split, named_layouts

    assert {layout_split(n, m) for n, m in HELD_OUT_LAYOUTS} == {"held-out"}
    assert {layout_split(n, m) for n, m in DEVELOPMENT_LAYOUTS} == {"development"}
    assert layout_split(4, 5) == "training" and layout_split(2, 5) == layout_split(9, 3) == "outside"
    rows = named_layouts(TABLE1_PRESETS)
    assert [r[0] for r in rows[:len(TABLE1_PRESETS)]] == list(TABLE1_PRESETS)
    assert {r[4] for r in rows[:len(TABLE1_PRESETS)]} == {"training"}
    assert sum(r[3] == "random" for r in rows) == len(HELD_OUT_LAYOUTS)
    assert set(held_out_layouts()) <= {r[0] for r in rows}
