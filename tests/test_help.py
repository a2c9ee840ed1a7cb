"""Every subcommand's --help: each default once, fixed values as choices, examples at the end,
no testing hooks."""

from __future__ import annotations

import re

import pytest

from amot_mj.commands import COMMANDS, main


def _help(name: str, capsys) -> str:
    assert main([name, "--help"]) == 0
    return capsys.readouterr().out


@pytest.mark.parametrize("name", list(COMMANDS))
def test_help_states_each_default_once_and_ends_with_examples(name, capsys):
    out = _help(name, capsys)
    for entry in re.split(r"\n  (?=-)", out):
        assert len(re.findall(r"\(default", entry, flags=re.IGNORECASE)) <= 1, entry
    assert "(default: None)" not in out
    tail = out.rstrip().split("\n")
    start = next(i for i, line in enumerate(tail) if line.startswith("examples:"))
    examples = [line.strip() for line in tail[start + 1:]]
    assert 2 <= len(examples) <= 3 and all(e.startswith(f"amot-mj {name}") for e in examples)
    assert "--stop-after" not in out


@pytest.mark.parametrize("name, shown", [
    ("train-executor", ["{ppo,dqn}", "{anywhere,coverable,mixed}", "{mean,midrange}"]),
    ("train-coordinator", ["{pairwise,entity,mlp}", "{joint,per-target}"]),
    ("train-marl", ["{mappo,maddpg}", "{native,warp}", "{cpu,cuda}"]),
    ("evaluate", ["{evaluation,validation,selection,test}"]),
    ("sweep", ["{test,evaluation}"]),
    ("bench", ["{projection,render,none}"]),
])
def test_fixed_values_are_choices(name, shown, capsys):
    out = _help(name, capsys)
    for s in shown:
        assert s in out, s


def test_a_value_outside_the_choices_is_refused(capsys):
    assert main(["train-marl", "--algo", "ppo"]) == 2
    err = capsys.readouterr().err
    assert "invalid choice: 'ppo'" in err and "mappo" in err


def test_every_example_parses(capsys):
    """The examples name options that exist, with values they take (each parses into its
    command's dataclass, without running)."""
    import importlib
    import shlex

    from amot_mj.cli import parse
    from amot_mj.train.settings import CoordinatorSettings, ExecutorSettings, MARLSettings

    settings = {"train-executor": ExecutorSettings, "train-coordinator": CoordinatorSettings,
                "train-marl": MARLSettings}
    for name, (module, _) in COMMANDS.items():
        cls = settings.get(name) or importlib.import_module(f"amot_mj.commands.{module}").Args
        out = _help(name, capsys)
        for line in out.split("examples:")[1].strip().splitlines():
            words = shlex.split(line.split("#")[0].split(">")[0])[2:]
            parse(cls, words)  # SystemExit(2) on a bad option


@pytest.mark.parametrize("what, first", [("presets", "n4m5 "), ("methods", "fixed "),
                                         ("fields", "name = "), ("layouts", "mounts: perimeter")])
def test_list_prints_one_line_each(what, first, capsys):
    assert main(["list", what]) == 0
    out = capsys.readouterr().out.splitlines()
    assert out[0].startswith(first)
    if what == "presets":
        from amot_mj.config import ALL_PRESETS

        assert [line.split()[0] for line in out] == list(ALL_PRESETS)
    if what == "fields":
        import dataclasses

        from amot_mj.config import Config

        assert [line.split(" = ")[0] for line in out] == [f.name for f in dataclasses.fields(Config)]
        assert any("# n, cameras on the boundary" in line for line in out)
    if what == "methods":
        from amot_mj.policies.registry import METHODS

        assert [line.split()[0] for line in out] == list(METHODS)
        assert all(len(line.split()) > 2 for line in out)  # each with its line


def test_a_full_disk_or_a_closed_pipe_ends_with_one_line():
    import subprocess
    import sys

    res = subprocess.run(f"{sys.executable} -m amot_mj.commands list fields > /dev/full",
                         shell=True, capture_output=True, text=True, check=False)
    assert res.returncode == 2 and res.stderr.count("\n") == 1, res.stderr
    assert "no space left" in res.stderr
    code = ("import sys; from amot_mj.commands import main; sys.stdout.close = None; "
            "sys.exit(main(['list', 'fields']))")
    proc = subprocess.Popen([sys.executable, "-c", code], stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, text=True)
    proc.stdout.close()  # the reader goes away before the output
    err = proc.stderr.read()
    assert proc.wait() == 2 and "closed the pipe" in err and "Traceback" not in err, err
