"""The console script amot-mj: its help, every subcommand's help, and each subcommand's one-line
refusal of a bad argument (exit status 2, before any work starts)."""

import subprocess
import sys

import pytest

from amot_mj.commands import COMMANDS, main


def test_help_lists_every_subcommand(capsys):
    assert main(["--help"]) == 0
    out = capsys.readouterr().out
    assert out.startswith("usage: amot-mj [--threads N] SUBCOMMAND")
    assert "--threads N" in out.split("options:")[1]
    for name in ("evaluate", "train-executor", "train-coordinator", "train-marl", "sweep",
                 "render", "record", "replay", "bench", "table", "plot", "list"):
        assert f"\n  {name} " in out, name
    assert set(COMMANDS) == {"evaluate", "train-executor", "train-coordinator", "train-marl",
                             "sweep", "render", "record", "replay", "bench", "table", "plot",
                             "list"}


def test_the_module_runs_as_the_console_script():
    out = subprocess.run([sys.executable, "-m", "amot_mj.commands", "--help"],
                         capture_output=True, text=True, timeout=120)
    assert out.returncode == 0 and "train-coordinator" in out.stdout
    bad = subprocess.run([sys.executable, "-m", "amot_mj.commands", "evaluate", "--episodes", "0"],
                         capture_output=True, text=True, timeout=300)
    assert bad.returncode == 2 and bad.stderr.count("\n") == 1
    assert bad.stderr.startswith("error: number of evaluation episodes 0")


@pytest.mark.parametrize("name", list(COMMANDS))
def test_every_subcommand_has_its_help(name, capsys):
    assert main([name, "--help"]) == 0
    assert capsys.readouterr().out.startswith(f"usage: amot-mj {name} ")


@pytest.mark.parametrize("name, args, says", [
    ("evaluate", ["--preset", "nope"], "unknown preset 'nope'"),
    ("train-executor", ["--total-steps", "0"], "--total-steps 0 is out of range"),
    ("train-coordinator", ["--total-steps", "0"], "--total-steps 0 is out of range"),
    ("train-marl", ["--algo", "mappo", "--n-envs", "0"], "--n-envs 0 is out of range"),
    ("sweep", ["{tmp}/no_such_sweep.yaml"], "no_such_sweep.yaml does not exist"),
    ("render", ["{tmp}/no_such.npz"], "no_such.npz does not exist"),
    ("record", ["--method", "nope", "--out", "{tmp}/x.npz"], "invalid choice: 'nope'"),
    ("replay", ["{tmp}/no_such.npz"], "no_such.npz does not exist"),
    ("bench", ["--presets", "nope"], "unknown preset 'nope'"),
    ("table", ["--episodes", "0"], "number of evaluation episodes 0"),
    ("plot", ["{tmp}/no_such_run"], "no_such_run does not exist"),
])
def test_each_subcommand_refuses_a_bad_argument_in_one_line(name, args, says, tmp_path, capsys,
                                                            monkeypatch):
    monkeypatch.chdir(tmp_path)  # nothing is written where the tests run
    assert main([name, *(a.format(tmp=tmp_path) for a in args)]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and err.startswith("error: ") and says in err, err
    assert not (tmp_path / "runs").exists() and not (tmp_path / "x.npz").exists()


def test_an_unknown_subcommand_is_refused_in_one_line(capsys):
    assert main(["evaluat"]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "unknown subcommand 'evaluat'" in err


# ---- one override mechanism: --set key=value, checked by Config ----
def test_set_overrides_any_config_field_through_every_config_building_command(tmp_path):
    import json

    from amot_mj.cli import config_overrides, parse
    from amot_mj.commands import (
        evaluate,
        record,
        render,
        train_coordinator,
        train_executor,
        train_marl,
    )
    from amot_mj.train.settings import SETTINGS

    for mod in (evaluate, record, render, train_coordinator, train_executor, train_marl):
        a = parse(getattr(mod, "Args", None) or SETTINGS[mod.__name__.rpartition(".")[2]], ["--set", "detector_noise_px=2.5", "mounts=[[0, 50], [50, 0]]",
                             "--set", "camera_init=random"])
        assert config_overrides(a)["detector_noise_px"] == 2.5, mod
        assert config_overrides(a)["mounts"] == [[0, 50], [50, 0]]
        assert config_overrides(a)["camera_init"] == "random"  # given twice: the values add up
    a = parse(SETTINGS["train_executor"], ["--set", "beta=1e-3", "executor_alpha=2E+0"])
    assert config_overrides(a)["beta"] == 0.001  # YAML 1.2 floats, not the strings of YAML 1.1
    assert config_overrides(a)["executor_alpha"] == 2.0
    out = tmp_path / "r.json"
    assert main(["evaluate", "--methods", "greedy", "--episodes", "1", "--no-progress",
                 "--set", "episode_steps=3", "detector_noise_px=4.0", "--out", str(out)]) == 0
    saved = json.loads(out.read_text())
    cfg = saved[0]["config"] if isinstance(saved, list) else saved["config"]
    assert cfg["episode_steps"] == 3 and cfg["detector_noise_px"] == 4.0


@pytest.mark.parametrize("args,says", [
    (["--set", "episode_steps"], "is not key=value"),
    (["--set", "=3"], "is not key=value"),
    (["--set", "no_such_field=1"], "unknown config field ['no_such_field']"),
    (["--set", "episode_steps=-5"], "episode_steps=-5 is out of range"),
    (["--set", "episode_steps=[1"], "not a YAML value"),
    (["--set", "beta=2024-13-45"], "a value cannot be read"),
    (["--set", "episode_steps=!!int x"], "a value cannot be read"),
    (["--set", "episode_steps=3", "episode_steps=4"], "give the value once"),
    (["--episode-steps", "3", "--set", "episode_steps=4"], "repeats --episode-steps"),
])
def test_set_refuses_bad_pairs_in_one_line(args, says, capsys):
    assert main(["evaluate", "--methods", "greedy", "--episodes", "1", "--no-progress", *args]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith("error: ") and says in err[0], err


def test_evaluate_help_names_every_method():
    from dataclasses import fields

    from amot_mj.commands.evaluate import Args
    from amot_mj.policies import METHODS

    field = next(f for f in fields(Args) if f.name == "methods")
    assert sorted(field.metadata["choices"]) == sorted(METHODS)  # --help lists the choices


# ---- the trainers' settings and hyperparameters check their values ----
@pytest.mark.parametrize("cls, bad, says", [
    ("ExecutorSettings", {"bc_noise": 1.5}, "--bc-noise 1.5 must be in [0, 1)"),
    ("ExecutorSettings", {"k": [11]}, "--k 11 is out of range"),
    ("ExecutorSettings", {"k": [1, 1, 2]}, "--k 1 1 2 names [1] more than once"),
    ("CoordinatorSettings", {"policy": "cnn"}, "--policy 'cnn' is not pairwise, entity or mlp"),
    ("CoordinatorSettings", {"policy": "entity", "hidden": 30},
     "--hidden 30 must be a multiple of --heads 4"),
    ("CoordinatorSettings", {"n_envs": 2, "workers": 3}, "--workers 3 must be in 0..--n-envs (2)"),
    ("MARLSettings", {"gamma": 1.5}, "--gamma 1.5 must be in (0, 1)"),
    ("MARLSettings", {"algo": "mappo", "critic_lr": 0.1}, "--critic-lr is a MADDPG setting"),
])
def test_each_trainers_settings_refuse_a_bad_value(cls, bad, says):
    from amot_mj.errors import UsageError
    from amot_mj.train import settings

    settings_cls = getattr(settings, cls)
    assert settings_cls().check() == settings_cls()  # the defaults pass
    with pytest.raises(UsageError) as err:
        settings_cls(**bad).check()
    assert says in str(err.value)


@pytest.mark.parametrize("which, bad, says", [
    ("mappo", {"lr": 0.0}, "MAPPOConfig.lr = 0.0 must be a number in (0, 1)"),
    ("mappo", {"gamma": 1.2}, "MAPPOConfig.gamma = 1.2 must be a number in (0, 1]"),
    ("mappo", {"total_steps": 0}, "MAPPOConfig.total_steps = 0 must be an integer >= 1"),
    ("mappo", {"clip": -0.1}, "MAPPOConfig.clip"),
    ("mappo", {"minibatches": 9, "rollout": 2, "n_envs": 4}, "exceeds the 8 samples"),
    ("maddpg", {"tau": 0.0}, "MADDPGConfig.tau = 0.0 must be a number in (0, 1]"),
    ("maddpg", {"explore_eps": 1.0}, "MADDPGConfig.explore_eps = 1.0 must be a number in [0, 1)"),
    ("maddpg", {"batch_size": 0}, "MADDPGConfig.batch_size = 0 must be an integer >= 1"),
])
def test_the_marl_hyperparameters_refuse_a_bad_value(which, bad, says):
    from amot_mj.errors import ConfigError
    from amot_mj.marl.maddpg import MADDPGConfig
    from amot_mj.marl.mappo import MAPPOConfig

    cls = MAPPOConfig if which == "mappo" else MADDPGConfig
    cls()  # the defaults pass
    with pytest.raises(ConfigError) as err:
        cls(**bad)
    assert says in str(err.value) and ("the default is" in str(err.value) or "fewer" in says
                                       or "exceeds" in says)
