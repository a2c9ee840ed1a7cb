"""The extras of pyproject.toml, and the install command an error names for a missing one, in the
form of the install at hand (a source checkout, or a wheel in site-packages)."""

import sys
from pathlib import Path

import pytest
import tomllib

from amot_mj import extras

ROOT = Path(__file__).resolve().parents[1]


def _project() -> dict:
    return tomllib.loads((ROOT / "pyproject.toml").read_text())["project"]


def test_extras_are_split_by_purpose_and_dev_has_them_all():
    opt = _project()["optional-dependencies"]
    assert {"train", "cluster", "viz", "gpu", "docs", "test", "dev"} <= set(opt)
    assert opt["dev"] == ["amot_mj[train,cluster,viz,gpu,docs,test]"]
    # every package the code imports from an extra is declared there (or in an extra it includes)
    for extra, pairs in extras.EXTRAS.items():
        declared = " ".join(opt[extra])
        for sub in ("train",) if extra == "cluster" else ():
            assert f"amot_mj[{sub}]" in declared
        for _, dist in pairs:
            assert dist in declared, (extra, dist)
    # the base package carries nothing that only training, sweeps, Rerun, Warp or the docs need
    base = " ".join(_project()["dependencies"])
    for pairs in extras.EXTRAS.values():
        for _, dist in pairs:
            assert f'"{dist}' not in base and not base.startswith(dist) and f" {dist}" not in base


def test_a_source_checkout_is_told_the_editable_form(monkeypatch):
    monkeypatch.chdir(ROOT)
    assert extras.source_root() == ROOT  # these tests run from the checkout
    assert extras.install_mode() == "source"
    assert extras.install_hint("viz") == 'pip install -e ".[viz]"'
    assert extras.install_hint() == "pip install -e ."


def test_from_another_folder_the_checkout_is_named(monkeypatch, tmp_path):
    monkeypatch.chdir(tmp_path)
    assert extras.install_hint("gpu") == f'pip install -e ".[gpu]" (from {ROOT})'


def test_a_wheel_install_is_told_the_package_form(monkeypatch, tmp_path):
    # a copy of the package in a site-packages folder, with no pyproject.toml above it
    site = tmp_path / "site-packages" / "amot_mj"
    site.mkdir(parents=True)
    assert extras.source_root(site) is None
    monkeypatch.setattr(extras, "source_root", lambda package_dir=None: None)
    monkeypatch.setattr(extras, "_direct_url", lambda: {"url": "file:///x/amot_mj.whl",
                                                        "archive_info": {}})
    assert extras.install_mode() == "installed"
    assert extras.install_hint("viz") == 'pip install "amot_mj[viz]"'
    assert extras.install_hint() == "pip install amot_mj"
    # pip install -e of a checkout whose package folder is elsewhere: direct_url.json says so
    monkeypatch.setattr(extras, "_direct_url", lambda: {"url": "file:///src",
                                                        "dir_info": {"editable": True}})
    assert extras.install_mode() == "source"


def test_an_unknown_extra_is_a_bug_caught_at_once():
    with pytest.raises(ValueError, match="unknown extra 'vis'"):
        extras.install_hint("vis")


@pytest.mark.parametrize("mode,hint", [("source", 'pip install -e ".[cluster]"'),
                                       ("installed", 'pip install "amot_mj[cluster]"')])
def test_a_missing_extra_names_itself_and_its_command(monkeypatch, mode, hint):
    monkeypatch.setattr(extras, "install_mode", lambda: mode)
    monkeypatch.setitem(sys.modules, "ray", None)  # import ray -> ImportError
    assert extras.missing("cluster") == ["ray"]
    with pytest.raises(extras.MissingExtraError, match=r"amot-mj sweep needs ray \(amot_mj's "
                       r"cluster extra\), which is not installed; install it: ") as err:
        extras.require("cluster", "amot-mj sweep")
    assert hint in str(err.value)
    with pytest.raises(extras.MissingExtraError, match="cluster extra") as err:
        extras.import_extra("ray", "cluster", "a sweep")
    assert hint in str(err.value)


def test_the_rerun_error_from_a_wheel_names_the_package_form(monkeypatch):
    from amot_mj.render import rerun as rrd

    monkeypatch.setattr(extras, "install_mode", lambda: "installed")
    monkeypatch.setitem(sys.modules, "rerun", None)
    with pytest.raises(rrd.RerunUnavailableError, match=r'pip install "amot_mj\[viz\]"'):
        rrd.import_rerun()


def test_training_without_tensorboard_names_the_train_extra(monkeypatch, tmp_path, capsys):
    from amot_mj.cli import run_main
    from amot_mj.commands import train_marl

    monkeypatch.setitem(sys.modules, "tensorboard", None)
    argv = ["--preset", "n4m5", "--total-steps", "64", "--runs-dir", str(tmp_path)]
    assert run_main(train_marl.main, argv) == 2
    err = capsys.readouterr().err
    assert "training needs tensorboard (amot_mj's train extra)" in err, err
    assert 'pip install -e ".[train]"' in err
    assert not any(tmp_path.iterdir())  # refused before any run folder


def test_every_install_hint_in_the_package_goes_through_the_helper():
    # a literal "pip install" in the package's code would not follow the install at hand
    for path in (ROOT / "amot_mj").rglob("*.py"):
        if path.name == "extras.py":
            continue
        for i, line in enumerate(path.read_text().splitlines(), 1):
            code = line.split("#")[0]
            if "pip install" in code and ('"' in code or "'" in code) and "``" not in code:
                raise AssertionError(f"{path.relative_to(ROOT)}:{i}: {line.strip()}")


def _blocked(monkeypatch, *names: str) -> None:
    """Make ``import name`` (and of its submodules already loaded) fail, as without the package."""
    for name in names:
        for loaded in [m for m in sys.modules if m == name or m.startswith(name + ".")]:
            monkeypatch.setitem(sys.modules, loaded, None)
        monkeypatch.setitem(sys.modules, name, None)


def _stats_aggregates():
    import numpy as np

    from amot_mj import stats

    stats.aggregates({"a": np.ones((2, 2))})


def _stats_profile(tmp_path):
    import numpy as np

    from amot_mj import stats

    stats.performance_profile_figure({"a": np.ones((2, 2))}, {"a": "A"}, tmp_path / "p.png", "t")


def _fsspec_store():
    """A URI that pyarrow does not open itself goes to fsspec."""
    import types

    from amot_mj.storage import store

    def from_uri(uri):
        raise ValueError(f"pyarrow opens no {uri}")

    real = store._pafs
    store._pafs = lambda: types.SimpleNamespace(FileSystem=types.SimpleNamespace(
        from_uri=from_uri))
    try:
        store.RunStore("gs://bucket/runs")
    finally:
        store._pafs = real


@pytest.mark.parametrize("blocked, extra, call", [
    (("pyarrow",), "cluster", lambda tmp: __import__("amot_mj.storage.store").storage.store
     .RunStore(tmp)),
    (("fsspec",), "cluster", lambda tmp: _fsspec_store()),
    (("rliable",), "cluster", lambda tmp: _stats_aggregates()),
    (("rliable",), "cluster", _stats_profile),
    (("tensorboard", "torch.utils.tensorboard"), "train",
     lambda tmp: __import__("amot_mj.runtime.progress").runtime.progress.ProgressLog(tmp, 10)),
    (("ray",), "cluster", lambda tmp: __import__("amot_mj.sweep.runner").sweep.runner
     ._run_jobs(None, [], [], print)),
    (("ray",), "cluster", lambda tmp: __import__("amot_mj.cluster.session").cluster.session
     .slots()),
    (("ray",), "cluster", lambda tmp: __import__("amot_mj.cluster.progress").cluster.progress
     .make_board()),
    (("ray",), "cluster", lambda tmp: __import__("amot_mj.cluster.tasks").cluster.tasks.get(None)),
], ids=["pyarrow", "fsspec", "rliable-aggregates", "rliable-profile", "tensorboard",
        "ray-runner", "ray-session", "ray-board", "ray-tasks"])
def test_a_library_path_without_its_package_names_the_extra(monkeypatch, tmp_path, blocked,
                                                            extra, call):
    import importlib

    for module in ("amot_mj.storage.store", "amot_mj.stats", "amot_mj.runtime.progress",
                   "amot_mj.sweep.runner", "amot_mj.cluster"):
        importlib.import_module(module)  # loaded first: the package is missing only for the call
    _blocked(monkeypatch, *blocked)
    with pytest.raises(extras.MissingExtraError, match=rf"amot_mj's {extra} extra") as err:
        call(tmp_path)
    assert "install it: pip install" in str(err.value)
