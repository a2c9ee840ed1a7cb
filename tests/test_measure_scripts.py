"""The scripts behind the docs' profile shares and servo-divergence figures."""

import cProfile
import importlib.util
import sys
from pathlib import Path

import pytest

from amot_mj.config import RIG_MIN_INERTIA, STABILITY_LIMIT
from amot_mj.errors import UsageError

ROOT = Path(__file__).resolve().parents[1]


def _script(name):
    spec = importlib.util.spec_from_file_location(f"script_{name}", ROOT / "scripts" / f"{name}.py")
    mod = sys.modules[spec.name] = importlib.util.module_from_spec(spec)  # for its dataclass
    spec.loader.exec_module(mod)
    return mod


def _inner_work():
    return sum(i * i for i in range(20000))


def _outer_work():
    return [_inner_work() for _ in range(5)]


def test_profile_share_gives_each_named_functions_share(tmp_path, capsys):
    prof = tmp_path / "p.prof"
    cProfile.runctx("_outer_work()", globals(), {}, str(prof))
    share = _script("profile_share")
    rows = share.main([str(prof), "(_outer_work)", "(_inner_work)"])
    (outer, outer_s, outer_share), (inner, inner_s, inner_share) = rows
    assert outer.endswith("(_outer_work)") and inner.endswith("(_inner_work)")
    assert 0 < inner_s <= outer_s and 0 < inner_share <= outer_share <= 1
    # relative to an entry, that entry is 100%
    (_, _, own), = share.main([str(prof), "(_outer_work)", "--of", "(_outer_work)"])
    assert own == pytest.approx(1.0)
    assert "(_inner_work)" in capsys.readouterr().out


def test_profile_share_refuses_an_ambiguous_pattern_and_a_file_that_is_no_profile(tmp_path):
    prof = tmp_path / "p.prof"
    cProfile.runctx("_outer_work()", globals(), {}, str(prof))
    share = _script("profile_share")
    with pytest.raises(UsageError, match="matches 2 entries.*make it longer"):
        share.main([str(prof), "_work)"])
    with pytest.raises(UsageError, match="matches 0 entries"):
        share.main([str(prof), "no_such_function"])
    junk = tmp_path / "junk.prof"
    junk.write_text("not a profile")
    with pytest.raises(UsageError, match="not a profile"):
        share.main([str(junk), "x"])


def test_servos_diverge_above_the_configs_limit_and_not_below_it(tmp_path):
    """The config's stiffness limit leaves a margin: at the stiffest servo it accepts the arena
    runs clean, and the first stiffness that diverges lies well above the limit."""
    servo = _script("servo_divergence")
    dt = 0.01
    accepted = STABILITY_LIMIT * RIG_MIN_INERTIA / dt ** 2
    (row,) = servo.main(["--timesteps", str(dt), "--kps", str(accepted), str(4 * accepted),
                         "--steps", "150", "--json", str(tmp_path / "s.json")])
    assert row["last_clean_kp"] == pytest.approx(accepted)
    assert row["first_diverging_kp"] == pytest.approx(4 * accepted)
    assert row["ratio"] > 2 * STABILITY_LIMIT
    assert (tmp_path / "s.json").stat().st_size > 0
    with pytest.raises(UsageError, match="increasing"):
        servo.main(["--kps", "500", "100"])


def test_bench_generalists_times_each_variant_against_the_first(tmp_path, capsys):
    bench = _script("bench_generalists")
    out = tmp_path / "g.json"
    record = bench.main(["--base", "hidden=8,heads=2,n_envs=2,rollout=10,minibatches=1",
                         "--variants", "base:", "one epoch:epochs=1", "--steps", "20",
                         "--rounds", "1", "--layouts", "{n: [3, 4], m: [3, 5], mounts: either}",
                         "--json", str(out)])
    base, fast = record["rows"]
    assert base["speedup"] == 1.0 and fast["fields"]["epochs"] == 1
    assert fast["steps_per_s"] > 0 and fast["budget_core_hours"] > 0
    assert "one epoch" in capsys.readouterr().out and out.stat().st_size > 0
    with pytest.raises(UsageError, match="not MAPPOConfig fields"):
        bench.main(["--variants", "x:no_such_field=1", "--steps", "1"])
    with pytest.raises(UsageError, match="variant 'x'.*epochs = 0"):
        bench.main(["--variants", "x:epochs=0", "--steps", "1"])


def test_generalist_dev_scores_a_mappo_generalist_beside_the_rules(tmp_path, capsys):
    from amot_mj.config import load_config
    from amot_mj.marl.mappo import MAPPOConfig, train_mappo

    cfg = load_config("train-layouts", episode_steps=10)
    hp = MAPPOConfig(total_steps=40, n_envs=2, rollout=10, minibatches=1, hidden=8, heads=2,
                     policy="entity", critic_blocks=0, eval_every=0, checkpoint_every=10 ** 6)
    train_mappo(cfg, tmp_path / "gen", hp, progress=False)
    dev = _script("generalist_dev")
    rows = dev.main(["--method", "mappo", "--path", str(tmp_path / "gen"), "--episodes", "1",
                     "--methods", "greedy", "--no-specialist"])
    assert set(rows) == {"mappo", "greedy"} and set(rows["mappo"]) == set(dev.layouts())
    assert "| generalist (mappo) |" in capsys.readouterr().out
    with pytest.raises(UsageError, match="no generalist coordinator"):
        dev.main(["--path", str(tmp_path / "gen"), "--episodes", "1"])


def test_oracle_time_gives_milliseconds_per_step_and_refuses_bad_counts(capsys):
    from amot_mj.errors import ConfigError, UsageError

    script = _script("oracle_time")
    out = script.main(["--layouts", "n3m4", "n8m10-random", "--episodes", "1", "--steps", "3"])
    assert set(out) == {"n3m4", "n8m10-random"} and all(v > 0 for v in out.values())
    assert "n8m10-random: " in capsys.readouterr().out
    with pytest.raises(UsageError, match="at least 1"):
        script.main(["--steps", "0"])
    with pytest.raises(ConfigError):
        script.main(["--layouts", "nowhere"])
