"""A sweep with a ``table`` section: generalists trained over the training layouts, then one
table over layouts (presets, a held-out layout zero-shot, a preset with a camera failing) on the
protocol-3 test split, with a specialists' sweep's runs as paired rows."""

import json
import subprocess
import sys
from pathlib import Path

import pytest

from amot_mj.errors import ConfigError
from amot_mj.sweep import load_sweep

ROOT = Path(__file__).resolve().parents[1]

EXECUTORS = """executors:
  k: [1, 2, 3, 4, 5, 6, 7, 8, 9, 10]
  total_steps: 64
  args: {n_envs: 1, net_arch: [8], episode_steps: 10, eval_every: 64, checkpoint_every: 64,
         targets: coverable}
"""
SPECIALISTS = f"""name: spec
protocol: 2
presets: [n4m5]
seeds: [0, 1]
{EXECUTORS}methods:
  hrl:
    total_steps: 32
    args: {{n_envs: 1, n_steps: 16, batch_size: 16, checkpoint_every: 16, set: [episode_steps=10]}}
  mappo:
    total_steps: match
    args: {{n_envs: 2, hidden: 8, checkpoint_every: 200, set: [episode_steps=10]}}
validation: {{every: 100}}
evaluate: {{episodes: 2, episode_steps: 10}}
"""
GENERALISTS = f"""name: gen
protocol: 3
presets: [train-layouts]
seeds: [0, 1]
{EXECUTORS}methods:
  hrl:
    total_steps: 32
    args: {{n_envs: 1, n_steps: 16, batch_size: 16, checkpoint_every: 16, policy: entity,
           hidden: 8, heads: 2, set: [episode_steps=10]}}
  mappo:
    total_steps: match
    args: {{n_envs: 2, hidden: 8, heads: 2, checkpoint_every: 200, critic_blocks: 0, epochs: 2,
           set: [episode_steps=10]}}
validation: {{every: 100}}
evaluate: {{episodes: 2, val_episodes: 2, episode_steps: 30}}
table:
  columns:
    - n4m5
    - n3m4-random
    - {{name: n4m5-failure, layout: n4m5, set: {{camera_failures: 1}}}}
  specialists: {{sweep: spec, presets: [n4m5], methods: [hrl, mappo]}}
"""


def write(tmp_path, name, text):
    f = tmp_path / f"{name}.yaml"
    f.write_text(text)
    return f


def sweep(f, *args):
    return subprocess.run([sys.executable, str(ROOT / "scripts" / "sweep.py"), str(f),
                           *map(str, args)], capture_output=True, text=True, cwd=ROOT,
                          timeout=1500)


@pytest.mark.parametrize("old,new,says", [
    ("protocol: 3", "protocol: 2", "set protocol: 3"),
    ("presets: [train-layouts]", "presets: [n4m5]", r"set presets: \[train-layouts\]"),
    ("    - n3m4-random", "    - n3m4-random\n    - n4m5", r"columns name \['n4m5'\] more than"),
    ("    - n3m4-random", "    - nowhere", r"columns\[1\]"),
    ("methods: [hrl, mappo]}", "methods: [hrl, ppo]}", r"methods \['ppo'\] are not sweep"),
    ("camera_failures: 1", "camera_failures: 99", r"columns\[2\].*camera_failures"),
])
def test_bad_table_sections_are_refused(tmp_path, old, new, says):
    assert old in GENERALISTS
    with pytest.raises(ConfigError, match=says):
        load_sweep(write(tmp_path, "g", GENERALISTS.replace(old, new, 1)))


def test_a_table_refuses_a_method_without_a_generalist(tmp_path):
    text = GENERALISTS.replace("methods:\n", "methods:\n  maddpg:\n    total_steps: match\n"
                               "    args: {n_envs: 2, hidden: 8}\n", 1)
    with pytest.raises(ConfigError, match=r"methods \['maddpg'\] have no layout-free policy"):
        load_sweep(write(tmp_path, "g", text))


def test_the_cells_pair_every_row_on_every_column(tmp_path):
    from amot_mj.report.over_layouts import cells, group_of

    spec = load_sweep(write(tmp_path, "g", GENERALISTS))
    assert spec.protocol == 3 and spec.validation.episodes == 30
    cs = cells(spec)
    by = {}
    for c in cs:
        by.setdefault(c.column.name, set()).add((c.row, c.seed))
    gen = {(r, s) for r in ("hrl_generalist", "mappo_generalist") for s in (0, 1)}
    untrained = {(r, None) for r in ("scripted", "greedy", "oracle", "fixed")}
    spec_rows = {(r, s) for r in ("hrl", "mappo") for s in (0, 1)}
    assert by["n3m4-random"] == gen | untrained  # no specialist was trained for it
    assert by["n4m5"] == by["n4m5-failure"] == gen | untrained | spec_rows
    assert [group_of(c) for c in spec.table.columns] == ["presets", "held-out", "events"]
    hrl = next(c for c in cs if c.row == "hrl" and c.seed == 1)
    assert (hrl.sweep, hrl.run_method, hrl.preset, hrl.method) == ("spec", "hrl", "n4m5", "hrl")


@pytest.mark.slow
def test_a_generalists_sweep_reports_one_table_over_layouts_on_test3(tmp_path):
    runs, res = tmp_path / "runs", tmp_path / "res"
    out = sweep(write(tmp_path, "spec", SPECIALISTS), "--runs", runs, "--results",
                tmp_path / "spec_res", "--no-report")
    assert out.returncode == 0, out.stdout + out.stderr
    g = write(tmp_path, "gen", GENERALISTS)
    out = sweep(g, "--runs", runs, "--results", res)
    assert out.returncode == 0, out.stdout + out.stderr
    table = json.loads((res / "table.json").read_text())
    assert table["split"] == "test3" and table["paired_vs"] == "hrl_generalist"
    assert (res / "protocol.json").is_file() and (res / "test3").is_dir()
    assert not (res / "test2").exists() and not (res / "test").exists()
    cols = ["n4m5", "n3m4-random", "n4m5-failure"]
    assert set(table["results"]["hrl_generalist"]) == set(cols)
    assert set(table["results"]["hrl"]) == {"n4m5", "n4m5-failure"}  # the specialist's own
    assert set(table["paired"]["mappo_generalist"]) == set(cols)
    assert set(table["oracle_normalised"]["scripted"]) == {"presets", "held-out", "events"}
    assert "held-out" not in table["oracle_normalised"]["hrl"]
    assert set(table["shipped_seeds"]) == {"hrl_generalist", "mappo_generalist"}
    # every row of a column read the same episodes, and the failure column failed a camera
    a = json.loads((res / "test3" / "greedy_n4m5-failure.json").read_text())
    b = json.loads((res / "test3" / "hrl_n4m5-failure_seed1.json").read_text())
    assert a["seeds"] == b["seeds"] and a["seeds"][0] == 6_000_000
    assert a["column"] == {"preset": "n4m5", "set": {"camera_failures": 1}}
    fails = json.loads((res / "test3" / "fixed_n4m5-failure.json").read_text())["per_episode"]
    whole = json.loads((res / "test3" / "fixed_n4m5.json").read_text())["per_episode"]
    assert all(f <= w for f, w in zip(fails["vdm2c"], whole["vdm2c"], strict=True))
    assert sum(fails["vdm2c"]) < sum(whole["vdm2c"])  # a camera failed: fewer pairs cover
    sel = json.loads((res / "sel" / "mappo_generalist_train-layouts_seed0.json").read_text())
    assert sel["seeds"][0] == 3_000_000
    # the generalist's executors track up to 10 targets: its bank's largest k, not the config's 7
    from amot_mj.config import load_config
    from amot_mj.envs import MultiCameraEnv
    from amot_mj.policies import make_policy

    gen = make_policy("hrl_generalist", MultiCameraEnv(load_config("n8m10", episode_steps=5)),
                      path=runs / "gen" / "seed0" / "coordinator_train-layouts")
    assert gen.executors.k_max == 10
    md = (res / "table.md").read_text()
    assert "Ours (HRL), generalist minus each method" in md and "Oracle-normalised" in md
    # shipping: each generalist's chosen seed, the hierarchy with its executors, and a record
    dest = tmp_path / "assets"
    out = subprocess.run([sys.executable, str(ROOT / "scripts" / "ship_policies.py"), "--sweep",
                          str(g), "--runs-dir", str(runs), "--results", str(res), "--dest",
                          str(dest)], capture_output=True, text=True, cwd=ROOT, timeout=600)
    assert out.returncode == 0, out.stdout + out.stderr
    record = json.loads((dest / "SHIPPED.json").read_text())["generalists"]
    seeds = table["shipped_seeds"]
    assert record["hrl_generalist/gen"]["seed"] == seeds["hrl_generalist"]
    assert record["mappo_generalist/gen"] == {
        "run": f"<runs>/gen/seed{seeds['mappo_generalist']}/mappo_train-layouts",
        "sweep": "gen", "seed": seeds["mappo_generalist"], "sweep_file": str(g)}
    env = MultiCameraEnv(load_config("n8m10", episode_steps=5))
    shipped = make_policy("hrl_generalist", env, path=dest / "hrl_generalist" / "gen")
    assert shipped.executors.k_max == 10
    assert (dest / f"executors_gen/seed{seeds['hrl_generalist']}/k10.pt").is_file()
    make_policy("mappo_generalist", env, path=dest / "mappo_generalist" / "gen")
    # a second report evaluates nothing again
    out = sweep(g, "--runs", runs, "--results", res, "--no-train")
    assert out.returncode == 0 and "evaluating" not in out.stdout, out.stdout + out.stderr


def test_the_generalists_sweep_gives_each_generalist_the_five_specialists_budget(tmp_path):
    """sweeps/generalists.yaml: every generalist's control steps, demonstrations counted, are
    the five presets' 5 x 657,120 to within one rollout; its table has the five presets, the
    six held-out layouts and n6m6 with a camera failing, and Table I v2's specialists."""
    from amot_mj.layouts import HELD_OUT_LAYOUTS
    from amot_mj.report.over_layouts import group_of
    from amot_mj.sweep import plan, search_jobs

    spec = load_sweep(ROOT / "sweeps" / "generalists.yaml")
    choice = {f"{m}/*": {"trial": 0, "args": {}} for m in ("hrl", "mappo")}
    jobs = {j.key: j for j in plan(spec, tmp_path, choice)}
    budgets = {m: jobs[f"seed3/{r}_train-layouts"].budget
               for m, r in (("hrl", "coordinator"), ("mappo", "mappo"), ("mappo_bc", "mappo_bc"))}
    assert budgets == {"hrl": 3_282_240, "mappo": 3_282_240, "mappo_bc": 3_282_240}
    assert abs(budgets["hrl"] - 5 * 657_120) <= 8 * 128 * 5  # one coordinator rollout
    assert sorted(k for j in jobs.values() if j.trainer == "executor"
                  and j.key.startswith("seed0/") for k in j.settings.k) == list(range(1, 11))
    assert jobs["seed0/mappo_bc_train-layouts"].settings.bc_steps == 70_000
    cols = spec.table.columns
    assert [group_of(c) for c in cols].count("held-out") == 2 * len(HELD_OUT_LAYOUTS)
    assert [c.name for c in cols if group_of(c) == "presets"] == spec.table.specialists.presets
    assert [(c.layout, c.set) for c in cols if group_of(c) == "events"] == [
        ("n6m6", {"camera_failures": 1})]
    assert spec.table.specialists.sweep == "table1_v2" and spec.protocol == 3
    assert {j.settings.preset for j in search_jobs(spec, tmp_path)
            if j.trainer != "executor"} == {"train-layouts"}


def test_shipping_a_generalists_sweep_before_its_report_says_so(tmp_path):
    out = subprocess.run([sys.executable, str(ROOT / "scripts" / "ship_policies.py"), "--sweep",
                          str(ROOT / "sweeps" / "generalists.yaml"), "--results",
                          str(tmp_path), "--dest", str(tmp_path / "assets")],
                         capture_output=True, text=True, cwd=ROOT, timeout=300)
    assert out.returncode != 0 and "table.json" in out.stderr, out.stderr
    assert "run the sweep's report first" in out.stderr
    assert not (tmp_path / "assets").exists()


def test_a_sweeps_generalist_is_tried_before_a_development_one(tmp_path, monkeypatch):
    from amot_mj.policies import shipped

    for name in ("dev", "generalists", "zz"):
        (tmp_path / "policies" / "hrl_generalist" / name).mkdir(parents=True)
    monkeypatch.setattr(shipped, "assets_dir", lambda: tmp_path)
    assert [p.name for p in shipped.generalist_folders("hrl_generalist")] == [
        "dev", "generalists", "zz"]  # no record: by name
    (tmp_path / "policies" / "SHIPPED.json").write_text(json.dumps({"generalists": {
        "hrl_generalist/dev": {"run": "r"}, "hrl_generalist/zz": {"run": "r", "sweep": "z"},
        "hrl_generalist/generalists": {"run": "r", "sweep": "generalists", "seed": 2}}}))
    assert [p.name for p in shipped.generalist_folders("hrl_generalist")] == [
        "generalists", "zz", "dev"]
    assert shipped.generalist_folders("mappo_generalist") == []


def test_an_evaluation_on_file_is_reused_only_for_its_own_column(tmp_path):
    """A cached evaluation is reused for the same episodes, training, column overrides and
    episode length; another column's overrides or length evaluate it again."""
    from amot_mj.report.over_layouts import _on_file
    from amot_mj.sweep.table_spec import Column

    col = Column("n6m6-failure", "n6m6", {"camera_failures": 1})
    f = tmp_path / "e.json"
    f.write_text(json.dumps({"episodes": 4, "run_fingerprint": "abc", "episode_steps": 30,
                             "column": {"preset": "n6m6", "set": {"camera_failures": 1}}}))
    assert _on_file(f, 4, "abc", col, 30)
    assert not _on_file(f, 5, "abc", col, 30)
    assert not _on_file(f, 4, "other", col, 30)
    assert not _on_file(f, 4, "abc", col, 40)
    assert not _on_file(f, 4, "abc", Column("n6m6-failure", "n6m6", {"camera_failures": 2}), 30)
    assert not _on_file(f, 4, "abc", Column("n6m6", "n6m6"), 30)
    assert not _on_file(f, 4, "abc", col, None)  # the preset's own 300 steps


def _fake_runs(root, with_specialists=True):
    for s in (0, 1):
        for run in ("gen/seed{s}/coordinator_train-layouts", "gen/seed{s}/mappo_train-layouts",
                    *(("spec/seed{s}/coordinator_n4m5", "spec/seed{s}/mappo_n4m5")
                      if with_specialists else ())):
            d = root / run.format(s=s)
            d.mkdir(parents=True, exist_ok=True)
            (d / "summary.json").write_text(json.dumps({"num_timesteps": 1, "seed": s}))


def _sent(monkeypatch, tmp_path, split, guard):
    """What `evaluate_cells` hands to Ray (nothing is run)."""
    import amot_mj.cluster
    from amot_mj.report.over_layouts import evaluate_cells

    sent = []

    def fake(items, runs, log, *a, on_result):
        for i, item in enumerate(items):
            sent.append(item)
            on_result(i, {"episodes": item["episodes"], "episode_steps": 30, "seeds": [0, 1],
                          "per_episode": {"vdm2c": [0.5, 0.6]}, "vdm2c": {"mean": 55.0}})

    monkeypatch.setattr(amot_mj.cluster, "evaluate_all", fake)
    spec = load_sweep(write(tmp_path, "g", GENERALISTS))
    out = evaluate_cells(spec, tmp_path / "runs", tmp_path / "res", split, guard=guard)
    return sent, out


def test_the_cells_reach_ray_with_their_runs_overrides_and_splits(monkeypatch, tmp_path):
    from amot_mj.errors import MissingFileError, ProtocolError

    _fake_runs(tmp_path / "runs", with_specialists=False)
    with pytest.raises(MissingFileError, match=r"hrl on n4m5 needs the finished run "
                                                r"spec/seed0/coordinator_n4m5"):
        _sent(monkeypatch, tmp_path, "evaluation", None)
    _fake_runs(tmp_path / "runs")  # the specialists' runs too
    with pytest.raises(ProtocolError, match="only after the protocol is frozen"):
        _sent(monkeypatch, tmp_path, "test3", None)
    sent, out = _sent(monkeypatch, tmp_path, "evaluation", None)  # the development split
    assert {i["split"] for i in sent} == {"evaluation", "selection"}
    sel = [i for i in sent if i["split"] == "selection"]
    assert {(i["method"], i["preset"]) for i in sel} == {
        ("hrl_generalist", "train-layouts"), ("mappo_generalist", "train-layouts")}
    fail = [i for i in sent if i["set"]]
    assert fail and all(i["set"] == {"camera_failures": 1} and i["preset"] == "n4m5"
                        for i in fail)
    spec_runs = {i["run"] for i in sent if i["method"] in ("hrl", "mappo")}
    assert spec_runs == {str(tmp_path / "runs" / "spec" / f"seed{s}" / r)
                         for s in (0, 1) for r in ("coordinator_n4m5", "mappo_n4m5")}
    # per column 4 generalist runs and 4 untrained rows, and 4 specialist runs on the two n4m5 ones
    assert len(out) - 1 == sum(i["split"] == "evaluation" for i in sent) == 12 + 8 + 12
    assert len(out["selection"]) == len(sel) == 4
    again, _ = _sent(monkeypatch, tmp_path, "test3", lambda: None)
    assert {i["split"] for i in again} == {"test3"}  # the selection runs are on file


def test_plan_prints_what_the_generalists_sweep_trains_and_starts_nothing(tmp_path, capsys):
    from amot_mj.commands.sweep import main

    assert main([str(ROOT / "sweeps" / "generalists.yaml"), "--plan", "--runs",
                 str(tmp_path / "runs")]) == 0
    out = capsys.readouterr().out
    assert "search: 10 executor trainings, 4 hrl trainings, 4 mappo trainings" in out
    assert "main: 50 executor trainings" in out
    for m in ("hrl", "mappo", "mappo_bc"):
        assert f"  {m}: 5 runs of 3,282,240 control steps" in out
    assert "main budgets together: 49,233,600 control steps" in out
    assert "one table over 12 columns" in out and "n6m6-failure" in out
    assert not (tmp_path / "runs").exists()
