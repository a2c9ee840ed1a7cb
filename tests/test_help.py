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


def _parsers():
    """(subcommand, parser) of every subcommand, built from its dataclass without running it."""
    import importlib

    from amot_mj.cli import build_parser
    from amot_mj.train.settings import SETTINGS

    for name, (module, _) in COMMANDS.items():
        cls = SETTINGS.get(module) or importlib.import_module(f"amot_mj.commands.{module}").Args
        yield name, build_parser(cls)


def _options():
    """(subcommand, action, its help as --help shows it) of every shown argument but --help."""
    import argparse

    for name, parser in _parsers():
        formatter = parser._get_formatter()
        for action in parser._actions:
            if action.help is argparse.SUPPRESS or isinstance(action, argparse._HelpAction):
                continue
            yield name, action, formatter._expand_help(action)


# The text options that take any value (a path, a preset or YAML file, a name, an address): the
# metavars that stand for no fixed set. Any other text option must have choices.
FREE_FORM = {"preset", "presets", "layout", "set", "path", "out", "rerun", "run_name", "runs_dir",
             "executors", "sweep", "runs", "storage", "scratch", "results", "address",
             "recording", "still_out", "camera", "sensing", "train_preset", "eval_preset",
             "curves", "run"}


def test_every_fixed_set_is_choices():
    """A text option is free-form (`FREE_FORM`) or lists its values; the methods are the
    registry's, in every subcommand that takes one."""
    from amot_mj.policies.registry import METHODS

    methods = {"method", "methods", "eval_methods"}
    seen = set()
    for name, action, _ in _options():
        if action.nargs == 0:  # a flag
            continue
        if action.dest in methods:
            assert tuple(action.choices) == METHODS, (name, action.dest)
            seen.add((name, action.dest))
        if action.choices is None:
            assert action.type is not str or action.dest in FREE_FORM, (
                f"{name} --{action.dest}: a text option with a CAPS metavar "
                f"({action.dest.upper()}); give its fixed values as choices, or add it to "
                "FREE_FORM if it takes any value")
        else:
            assert all(isinstance(c, str) for c in action.choices), (name, action.dest)
    assert seen >= {("evaluate", "methods"), ("table", "methods"), ("render", "method"),
                    ("record", "method"), ("bench", "eval_methods")}, seen


def test_every_default_once_in_one_form():
    """An option with a default says it once, as "(default: X)"; one whose default is None says
    at most what None stands for, in the same form; "default" appears in no other phrasing, and
    no default reads as Python (None, True, a list's brackets)."""
    import argparse

    for name, action, text in _options():
        where = f"{name} {'/'.join(action.option_strings) or action.dest}: {text!r}"
        marks = text.count("(default: ")
        if action.default in (None, [], (), argparse.SUPPRESS):
            assert marks <= 1, where
        else:
            assert marks == 1, where
        assert len(re.findall("default", text, flags=re.IGNORECASE)) == marks, where
        assert not re.search(r"\(default: (None|True|False|\[)", text), where
        if action.nargs == 0:  # a flag: on or off
            assert re.search(r"\(default: (on|off)\)$", text), where


def test_the_formatter_adds_a_default_only_where_the_help_lacks_it():
    from dataclasses import dataclass

    from amot_mj.cli import arg, build_parser

    @dataclass
    class Args:
        """A test command."""

        a: int = arg(3, "plain")
        b: str | None = arg(None, "given (default: the preset's)")
        c: str = arg("x", "said (default: x)")
        d: bool = arg(False, "a flag")
        e: list[str] = arg(default_factory=lambda: ["p", "q"], help="a list", choices=("p", "q"))
        f: str = arg("50%", "a percent")

    out = build_parser(Args).format_help()
    flat = " ".join(out.split())
    assert "plain (default: 3)" in flat and "given (default: the preset's)" in flat
    assert "said (default: x)" in flat and flat.count("(default: x)") == 1
    assert "a flag (default: off)" in flat and "a list (default: p q)" in flat
    assert "a percent (default: 50%)" in flat
    assert "--e {p,q} [...]" in flat and "[{p,q} ...]" not in flat


def test_every_example_parses(capsys):
    """The examples name options that exist, with values they take (each parses into its
    command's dataclass, without running)."""
    import importlib
    import shlex

    from amot_mj.cli import parse
    from amot_mj.train.settings import SETTINGS

    for name, (module, _) in COMMANDS.items():
        cls = SETTINGS.get(module) or importlib.import_module(f"amot_mj.commands.{module}").Args
        out = _help(name, capsys)
        for line in out.split("examples:")[1].strip().splitlines():
            words = shlex.split(line.split("#")[0].split(">")[0])[2:]
            parse(cls, words)  # SystemExit(2) on a bad option


@pytest.mark.parametrize("what, first", [("presets", "n4m5 "), ("methods", "fixed "),
                                         ("fields", "name = "), ("layouts", "n4m5 ")])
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
    if what == "layouts":  # every named layout --layout takes, with its n, m, mounts and split
        from amot_mj.config import load_config

        names = [line.split()[0] for line in out]
        assert names == ["n4m5", "n4m6", "n4m7", "n6m5", "n6m6", "n3m6", "n7m9", "n8m5", "n5m6",
                         "n8m10", "n3m4", "n5m6-random", "n8m10-random", "n3m4-random"]
        for name, line in zip(names, out, strict=True):
            cfg = load_config(name)
            assert f" {cfg.n_cameras} cameras, {cfg.n_targets} targets, " in line, line
            split = ("held-out" if name.startswith(("n5m6", "n8m10", "n3m4")) else
                     "development" if name in ("n3m6", "n7m9", "n8m5") else "training")
            mounts = "random" if name.endswith("-random") else "perimeter"
            assert f"{mounts} mounts, {split}" in line, line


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


def test_evaluate_names_every_shipped_preset(capsys):
    """evaluate --preset lists the occluder presets beside the Table I ones."""
    from amot_mj.config import ALL_PRESETS

    main(["evaluate", "--help"])
    text = " ".join(capsys.readouterr().out.split())
    block = text[text.index("--preset PRESET preset"):text.index("--layout LAYOUT a layout")]
    assert all(p in block for p in ALL_PRESETS), block
