"""Protocol 2: the freeze hashes the sweep file, the code's git tree and the commit, and a test
split is evaluated only while all three match; the selection seeds, the second test split and
>= 30 validation episodes per check; a first-protocol record (Table I v1's) is still read."""

import json
import os
import re
import shutil
import subprocess
from pathlib import Path

import pytest

from amot_mj.errors import ConfigError, ProtocolError
from amot_mj.report import check_frozen, freeze_protocol
from amot_mj.report.freeze import checkout_identity, code_digest
from amot_mj.sweep import MethodSpec, SweepSpec, load_sweep

ROOT = Path(__file__).resolve().parents[1]
SMOKE = ROOT / "sweeps" / "smoke.yaml"
GIT_ENV = {**os.environ, "GIT_AUTHOR_NAME": "t", "GIT_AUTHOR_EMAIL": "t@example.org",
           "GIT_COMMITTER_NAME": "t", "GIT_COMMITTER_EMAIL": "t@example.org"}


def git(repo: Path, *args: str) -> str:
    out = subprocess.run(["git", "-C", str(repo), *args], capture_output=True, text=True,
                         env=GIT_ENV, check=True)
    return out.stdout.strip()


@pytest.fixture
def repo(tmp_path):
    """A git checkout with a tiny amot_mj/ and a sweep file, committed."""
    r = tmp_path / "repo"
    (r / "amot_mj").mkdir(parents=True)
    (r / "amot_mj" / "__init__.py").write_text("X = 1\n")
    (r / "sweeps").mkdir()
    (r / "sweeps" / "s.yaml").write_text("name: s\nprotocol: 2\n")
    git(r, "init", "-q")
    git(r, "add", "-A")
    git(r, "commit", "-qm", "first")
    return r


def commit(repo: Path, path: str, text: str) -> None:
    (repo / path).write_text(text)
    git(repo, "add", "-A")
    git(repo, "commit", "-qm", f"change {path}")


def test_a_freeze_records_the_sweep_file_the_code_tree_and_the_commit(repo, tmp_path):
    sweep, res = repo / "sweeps" / "s.yaml", tmp_path / "res"
    rec = freeze_protocol(sweep, res, root=repo)
    assert rec["code_tree"] == git(repo, "rev-parse", "HEAD:amot_mj")
    assert rec["commit"] == git(repo, "rev-parse", "HEAD")
    import hashlib

    assert rec["sweep_sha256"] == hashlib.sha256(sweep.read_bytes()).hexdigest()
    assert json.loads((res / "protocol.json").read_text()) == rec
    check_frozen(rec, sweep, root=repo)  # the same checkout: admitted
    assert freeze_protocol(sweep, res, root=repo) == rec


def test_the_freeze_refuses_a_changed_code_tree(repo, tmp_path):
    sweep, res = repo / "sweeps" / "s.yaml", tmp_path / "res"
    rec = freeze_protocol(sweep, res, root=repo)
    commit(repo, "amot_mj/__init__.py", "X = 2\n")
    with pytest.raises(ProtocolError, match=r"git tree of amot_mj/ .*check out commit "
                                            + rec["commit"]):
        check_frozen(rec, sweep, root=repo)
    with pytest.raises(ProtocolError, match="git tree of amot_mj/"):
        freeze_protocol(sweep, res, root=repo)


def test_the_freeze_refuses_another_sweep_file(repo, tmp_path):
    sweep, res = repo / "sweeps" / "s.yaml", tmp_path / "res"
    rec = freeze_protocol(sweep, res, root=repo)
    sweep.write_text("name: s\nprotocol: 2\nseeds: [0]\n")
    with pytest.raises(ProtocolError, match=r"sweep file's sha256 .*restore the sweep file"):
        check_frozen(rec, sweep, root=repo)


def test_the_freeze_refuses_another_commit(repo, tmp_path):
    sweep, res = repo / "sweeps" / "s.yaml", tmp_path / "res"
    rec = freeze_protocol(sweep, res, root=repo)
    commit(repo, "README.md", "a change outside amot_mj/\n")
    assert git(repo, "rev-parse", "HEAD:amot_mj") == rec["code_tree"]
    with pytest.raises(ProtocolError, match=r"froze the commit .*check out commit"):
        check_frozen(rec, sweep, root=repo)


def test_no_freeze_over_uncommitted_code_or_outside_a_checkout(repo, tmp_path):
    sweep = repo / "sweeps" / "s.yaml"
    (repo / "amot_mj" / "new.py").write_text("Y = 1\n")
    with pytest.raises(ProtocolError, match=r"uncommitted changes \(amot_mj/new.py\).*commit"):
        freeze_protocol(sweep, tmp_path / "res", root=repo)
    assert not (tmp_path / "res" / "protocol.json").exists()

    inner = repo / "sub"  # a folder inside a checkout is not the checkout's root: no git identity
    (inner / "amot_mj").mkdir(parents=True)
    (inner / "amot_mj" / "x.py").write_text("X = 1\n")
    assert checkout_identity(inner)["code_tree"] is None


def test_an_installed_package_is_frozen_and_checked_by_its_files(repo, tmp_path):
    """Outside a git checkout (an installed wheel) the package's files identify the code: a
    freeze there records them, and a changed file is refused; a checkout's freeze is never
    checked from outside one."""
    sweep = repo / "sweeps" / "s.yaml"
    wheel = tmp_path / "site-packages"
    shutil.copytree(repo / "amot_mj", wheel / "amot_mj")
    rec = freeze_protocol(sweep, tmp_path / "res", root=wheel)
    assert rec["code_tree"] is None and rec["commit"] is None
    assert rec["code_sha256"] == code_digest(wheel)
    check_frozen(rec, sweep, root=wheel)  # the same files: admitted
    (wheel / "amot_mj" / "x.py").write_text("X = 2\n")
    with pytest.raises(ProtocolError, match="installed package's files"):
        check_frozen(rec, sweep, root=wheel)
    in_repo = freeze_protocol(sweep, tmp_path / "res2", root=repo)
    with pytest.raises(ProtocolError, match="frozen in a git checkout"):
        check_frozen(in_repo, sweep, root=wheel)


def test_table_one_v1s_record_is_read_but_admits_no_new_test_evaluation(tmp_path):
    res = tmp_path / "res"
    res.mkdir()
    shutil.copy(ROOT / "results" / "table1" / "protocol.json", res / "protocol.json")
    rec = freeze_protocol(ROOT / "sweeps" / "table1.yaml", res)
    assert "code_tree" not in rec and rec["sweep_sha256"]
    with pytest.raises(ProtocolError, match="first-protocol record"):
        check_frozen(rec, ROOT / "sweeps" / "table1.yaml")
    with pytest.raises(ProtocolError, match="froze another sweep file"):
        freeze_protocol(SMOKE, res)


def _cells(monkeypatch, tmp_path, split, guard):
    """What `evaluate_runs` hands to Ray for a protocol-2 sweep (nothing is run)."""
    import amot_mj.cluster
    from amot_mj.report import evaluate_runs

    sent = []

    def fake(items, runs, log, *a, on_result):
        for i, item in enumerate(items):
            sent.append(item)
            on_result(i, {"episodes": item["episodes"], "per_episode": {"vdm2c": [0.5]}})

    monkeypatch.setattr(amot_mj.cluster, "evaluate_all", fake)
    spec = SweepSpec("s", ["n4m5"], [0], {"mappo": MethodSpec(1)}, protocol=2)
    evaluate_runs(spec, tmp_path / "runs", tmp_path / "res", 3, 30, split=split, guard=guard)
    return sent


def test_a_test_split_is_evaluated_only_through_the_freezes_check(monkeypatch, tmp_path):
    def refuse():
        raise ProtocolError("differs")

    with pytest.raises(ProtocolError, match="differs"):
        _cells(monkeypatch, tmp_path, "test2", refuse)
    with pytest.raises(ProtocolError, match="only after the protocol is frozen"):
        _cells(monkeypatch, tmp_path, "test2", None)
    sent = _cells(monkeypatch, tmp_path, "test2", lambda: None)
    assert {i["split"] for i in sent} == {"test2", "selection"}  # never validation
    assert {i["episodes"] for i in sent if i["split"] == "selection"} == {30}
    dev = _cells(monkeypatch, tmp_path / "dev", "evaluation", None)  # no test split: no check
    assert {i["split"] for i in dev} == {"evaluation", "selection"}


def protocol_two(tmp_path, **subs):
    text = SMOKE.read_text().replace("name: smoke", "name: smoke\nprotocol: 2")
    for old, new in subs.items():
        assert re.search(old, text), old
        text = re.sub(old, new, text, count=1)
    f = tmp_path / "s.yaml"
    f.write_text(text)
    return f


def test_protocol_two_validates_on_at_least_30_episodes(tmp_path):
    ok = protocol_two(tmp_path, **{r" eval_episodes: 1,": "",
                                   r"validation: \{every: 200, episodes: 1\}":
                                   "validation: {every: 200}",
                                   r", val_episodes: 1, episode_steps": ", episode_steps"})
    spec = load_sweep(ok)
    assert spec.protocol == 2 and spec.validation.episodes == 30
    assert spec.evaluate.val_episodes == 30
    from amot_mj.sweep import executor_jobs, read_choice, search_jobs
    from amot_mj.sweep.jobs import plan

    for j in executor_jobs(spec, tmp_path) + search_jobs(spec, tmp_path):
        assert j.settings.eval_episodes == 30, j.key  # the executors too
    assert read_choice(spec, tmp_path) is None
    trials = {f"{m}/*": {"trial": 0, "args": {}} for m in ("hrl", "mappo")}
    assert {j.settings.eval_episodes for j in plan(spec, tmp_path, trials)} == {30}
    assert load_sweep(SMOKE).protocol == 1 and load_sweep(SMOKE).validation.episodes == 1
    for field, sub in ((r"validation\.episodes",
                        {r" eval_episodes: 1,": "",
                         r"validation: \{every: 200, episodes: 1\}":
                         "validation: {every: 200, episodes: 29}"}),
                       (r"executors\.args\.eval_episodes",
                        {r"validation: \{every: 200, episodes: 1\}": "validation: {every: 200}"})):
        with pytest.raises(ConfigError, match=field + r" = (1|29): protocol 2 .* at least 30"):
            load_sweep(protocol_two(tmp_path, **sub))
    with pytest.raises(ConfigError, match=r"protocol = 4 must be one of \(1, 2, 3\)"):
        load_sweep(protocol_two(tmp_path, **{"protocol: 2": "protocol: 4"}))
