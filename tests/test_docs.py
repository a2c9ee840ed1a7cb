"""The docs site builds strictly, has every page, and its tables (and the README's) are what
scripts/docs_tables.py writes from the committed JSON."""

import importlib.util
import json
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
_spec = importlib.util.spec_from_file_location("docs_tables", ROOT / "scripts" / "docs_tables.py")
docs_tables = importlib.util.module_from_spec(_spec)
sys.modules["docs_tables"] = docs_tables
_spec.loader.exec_module(docs_tables)

PAGES = {"Getting started": "getting-started.md", "Environments": "environments.md",
         "Methods": "methods.md", "Design": "design.md",
         "Reconstruction and occluders": "reconstruction.md",
         "Training and sweeps": "training.md", "Recording, replay and video": "recording.md",
         "Results": "results.md", "Ablations": "ablations.md", "Benchmarks": "benchmarks.md",
         "Errors and limits": "errors.md", "API reference": "api.md"}


def _mkdocs(root: Path, site: Path) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-m", "mkdocs", "build", "--strict", "-f",
                           str(root / "mkdocs.yml"), "-d", str(site)],
                          capture_output=True, text=True, cwd=root, timeout=600)


def _copy_docs(tmp: Path) -> Path:
    """The parts of the repository the site is built from."""
    root = tmp / "repo"
    for d in ("docs", "amot_mj", "videos"):
        shutil.copytree(ROOT / d, root / d, ignore=shutil.ignore_patterns("__pycache__"))
    for f in ("mkdocs.yml", "CHANGELOG.md"):
        shutil.copy(ROOT / f, root / f)
    for png in ROOT.glob("results/**/*.png"):
        (root / png.relative_to(ROOT)).parent.mkdir(parents=True, exist_ok=True)
        shutil.copy(png, root / png.relative_to(ROOT))
    return root


def test_the_site_builds_strictly(tmp_path):
    out = _mkdocs(ROOT, tmp_path / "site")
    assert out.returncode == 0, out.stderr[-3000:]
    for page in PAGES.values():
        assert (tmp_path / "site" / page.removesuffix(".md") / "index.html").is_file(), page
    api = (tmp_path / "site" / "api" / "index.html").read_text()
    assert "amot_mj.config.load_config" in api  # mkdocstrings rendered the reference
    env = (tmp_path / "site" / "environments" / "index.html").read_text()
    assert "Observation space" in env  # the environments' manuals from their docstrings


@pytest.mark.parametrize("bad", ["[a link](no-such-page.md)", "::: amot_mj.no_such_module"])
def test_a_broken_link_or_reference_fails_the_build(tmp_path, bad):
    root = _copy_docs(tmp_path)
    page = root / "docs" / "methods.md"
    page.write_text(page.read_text() + f"\n\n{bad}\n")
    out = _mkdocs(root, tmp_path / "site")
    assert out.returncode != 0


def test_the_docs_have_every_page_in_the_nav():
    import yaml

    nav = yaml.safe_load((ROOT / "mkdocs.yml").read_text().split("\nhooks:")[0])["nav"]
    entries = {k: v for item in nav for k, v in item.items()}
    for title, page in PAGES.items():
        assert entries.get(title) == page, title
        assert (ROOT / "docs" / page).is_file(), page


def test_every_table_equals_what_the_generator_writes_now():
    """README.md and docs/*.md hold exactly what scripts/docs_tables.py makes of the committed
    JSON (after a new sweep or benchmark: python scripts/docs_tables.py)."""
    for page in docs_tables.pages():
        text = page.read_text()
        assert docs_tables.rewrite(text, page.name) == text, page
    used = docs_tables.used()
    assert used == set(docs_tables.TABLES), set(docs_tables.TABLES) ^ used  # none left unused
    assert "table1:vdm2c" in docs_tables._MARK.findall((ROOT / "README.md").read_text())
    assert docs_tables.main(["--check"]) == 0


def test_a_table_is_rewritten_between_its_markers_only():
    tables = {"t:one": lambda: "| a |\n|---|\n| 1 |"}
    text = "head\n<!-- t:one -->\nstale\n<!-- /t:one -->\ntail <!-- not:a-table"
    out = docs_tables.rewrite(text, tables=tables)
    assert out == "head\n<!-- t:one -->\n| a |\n|---|\n| 1 |\n<!-- /t:one -->\ntail <!-- not:a-table"
    assert docs_tables.rewrite(out, tables=tables) == out
    with pytest.raises(docs_tables.TableError, match="unknown table 'x:y'"):
        docs_tables.rewrite("<!-- x:y -->\n<!-- /x:y -->", tables=tables)
    with pytest.raises(docs_tables.TableError, match="no closing"):
        docs_tables.rewrite("<!-- t:one -->\n", tables=tables)


def test_table1_reads_new_methods_and_sections_from_the_json(tmp_path, monkeypatch):
    """A new method column appears without a change to the generator; a missing section names
    the file and the key."""
    cell = {"seed_means": [70.0, 72.0], "mean": 71.0}
    res = {"n4m5": {"greedy": {"seed_means": [60.0], "mean": 60.0}, "hrl": cell,
                    "new_method": {"seed_means": [80.0, 82.0, 84.0], "mean": 82.0}}}
    (tmp_path / "results" / "s").mkdir(parents=True)
    (tmp_path / "results" / "s" / "table1.json").write_text(json.dumps(
        {"seeds": [0, 1, 2], "episodes": 50, "results": res}))
    monkeypatch.setattr(docs_tables.common, "ROOT", tmp_path)
    out = docs_tables._sweep_tables("s")["s:vdm2c"]()
    assert "| preset | Greedy | Ours (HRL) | new_method |" in out
    assert "| n4m5 | 60.00 ± 0.00 | 71.00 ± 1.41 | 82.00 ± 2.00 |" in out
    assert "| mean | 60.00 | 71.00 | 82.00 |" in out
    with pytest.raises(docs_tables.TableError, match="results/s/table1.json n4m5: no key 'rmse'"):
        docs_tables._sweep_tables("s")["s:rmse"]()


def test_the_benchmark_tables_come_from_their_json(tmp_path, monkeypatch):
    (tmp_path / "results").mkdir()
    res = {"MultiCameraEnv": {"n4m5": {"steps_per_s": 10.0, "floor_steps_per_s": 20.0,
                                       "ratio": 2.0}}}
    (tmp_path / "results" / "bench.json").write_text(json.dumps(res))
    monkeypatch.setattr(docs_tables.common, "ROOT", tmp_path)
    out = docs_tables.rewrite("a\n<!-- bench:env -->\nold\n<!-- /bench:env -->\nb")
    assert "| MultiCameraEnv | n4m5 | 10 | 20 | 2.00 |" in out and "old" not in out


def test_the_reading_of_table1_counts_leads_by_the_lower_confidence_bound(tmp_path, monkeypatch):
    """A lead needs the interval's lower end above 0; the variant and the ceiling are no
    baselines; a preset without every lead says which baseline and its interval."""
    res = {"n4m5": {"paired": {"greedy": [5.0, 4.0, 6.0], "scripted": [1.0, -0.2, 2.0],
                               "hrl_bc": [-1.0, -2.0, -0.5], "oracle": [-5.0, -6.0, -4.0]}},
           "n4m6": {"paired": {"greedy": [5.0, 4.0, 6.0], "scripted": [1.0, 0.0, 2.0]}},
           "n6m5": {"paired": {"greedy": [5.0, 4.0, 6.0], "mappo_bc": [0.5, 0.1, 0.9]}},
           "n6m6": {"paired": {"hrl_bc": [1.0, 0.5, 1.5]}}}  # no baseline: not a lead
    (tmp_path / "results" / "s").mkdir(parents=True)
    (tmp_path / "results" / "s" / "table1.json").write_text(json.dumps(
        {"split": "test", "results": res}))
    monkeypatch.setattr(docs_tables.common, "ROOT", tmp_path)
    tables = docs_tables.parity_tables("s")
    # the episode-only paired table and the sections this JSON lacks are not offered
    assert {"s:paired", "s:shipped-executors", "s:rmse", "s:diagnostics"}.isdisjoint(tables)
    assert {"s:vdm2c", "s:reading", "s:hierarchical", "s:aggregates"} <= set(tables)
    out = tables["s:reading"]()
    assert "on the test split: 1 of 4 presets" in out
    assert "| n6m6 | no baseline | none | none |" in out
    assert "| n4m5 | no | Greedy | Scripted (pair rule + midrange) (+1.00 [-0.20, +2.00]) |" in out
    assert "| n4m6 | no | Greedy | Scripted (pair rule + midrange) (+1.00 [+0.00, +2.00]) |" in out
    assert "| n6m5 | yes | Greedy, MAPPO + imitation | none |" in out


def test_the_reading_over_layouts_names_matches_wins_and_neither(tmp_path, monkeypatch):
    """The generalist matches its specialist where the CI of the difference contains 0 or lies
    above it, beats the scripted rule where the CI lies above 0, and a column with neither is
    named."""
    from tables_layouts import layouts_tables

    cols = [{"name": "n4m5", "group": "presets"}, {"name": "n6m6", "group": "presets"},
            {"name": "n8m10", "group": "held-out"}, {"name": "n3m4", "group": "held-out"}]
    cell = {"seed_means": [80.0, 82.0], "mean": 81.0}
    d = {"split": "test3", "episodes": 50, "columns": cols, "paired_vs": "hrl_generalist",
         "results": {"hrl_generalist": {c["name"]: cell for c in cols},
                     "hrl": {"n4m5": cell, "n6m6": cell}},
         "paired": {"hrl": {"n4m5": [-0.5, -1.2, 0.1], "n6m6": [-1.5, -2.0, -1.0]},
                    "scripted": {"n4m5": [1.0, 0.2, 1.8], "n6m6": [-0.2, -0.9, 0.4],
                                 "n8m10": [2.0, 1.0, 3.0], "n3m4": [0.5, -0.1, 1.1]}},
         "oracle_normalised": {"hrl_generalist": {"presets": 0.5, "held-out": 0.4}}}
    (tmp_path / "results" / "g").mkdir(parents=True)
    (tmp_path / "results" / "g" / "table.json").write_text(json.dumps(d))
    monkeypatch.setattr(docs_tables.common, "ROOT", tmp_path)
    tables = layouts_tables("g")
    out = tables["g:reading"]()
    assert "matches its specialist on 1 of 2 columns with a specialist" in out
    assert "beats the scripted rule on 1 of 2 held-out layouts" in out
    assert "does neither on n6m6, n3m4" in out
    assert "| n4m5 | presets | -0.50 [-1.20, +0.10]: matches | +1.00 [+0.20, +1.80]: beats |" in out
    assert "| n8m10 | held-out | - | +2.00 [+1.00, +3.00]: beats |" in out
    assert "81.00 ± 1.41" in tables["g:table"]() and "| - |" in tables["g:table"]()
    assert "| presets (2) | held-out (2) |" in tables["g:normalised"]()


def test_the_time_table_sums_recorded_seconds_by_group(tmp_path, monkeypatch):
    res = tmp_path / "results" / "s"
    (res / "test").mkdir(parents=True)
    (res / "table1.json").write_text(json.dumps({"results": {"n4m5": {}, "n6m5": {}}}))
    rows = [("search/hrl_n4m6_t0", 360), ("search/seed0/executors/k1", 360),
            ("seed0/executors/k1", 1800), ("seed0/coordinator_n4m5", 3600),
            ("seed1/coordinator_bc_n6m5", 1800), ("seed0/mappo_bc_n4m5", 7200)]
    (res / "manifest.json").write_text(json.dumps(
        {"runs": [{"key": k, "wall_s": w} for k, w in rows]}))
    (res / "test" / "a.json").write_text(json.dumps({"wall_s": 1800}))
    (res / "test" / "b.json").write_text(json.dumps({"wall_s": 1800}))
    monkeypatch.setattr(docs_tables.common, "ROOT", tmp_path)
    out = docs_tables.time_table("s")
    assert "| search on record (every trial, with the hierarchy's own executors) | 2 | 0.20 |" in out
    assert "| executors (7 per training seed) | 1 | 0.50 |" in out
    assert "| Ours (HRL): coordinators | 1 | 1.00 |" in out
    assert "| HRL + imitation: coordinators | 1 | 0.50 |" in out
    assert "| MAPPO + imitation | 1 | 2.00 |" in out
    assert "| **training, all** | 6 | **4.20** |" in out and "| evaluation: test | 2 | 1.00 |" in out
    assert "not timed" not in out
    (res / "search_round1").mkdir()  # an earlier, untimed round is said to be left out
    assert ("trainings of the earlier search round in `results/s/search_round1/` were not timed"
            in docs_tables.time_table("s"))
    (res / "search_round2").mkdir()
    assert ("search rounds in `results/s/search_round1/`, `results/s/search_round2/` were not"
            in docs_tables.time_table("s"))
    (res / "manifest.json").write_text(json.dumps({"runs": [{"key": "seed0/x_n4m5"}]}))
    with pytest.raises(docs_tables.TableError, match="seed0/x_n4m5 has no recorded wall_s"):
        docs_tables.time_table("s")


def test_the_wall_time_table_comes_from_timing_json(tmp_path, monkeypatch):
    rec = {"cores": 2, "wall_s": {"trainings": 3600.0, "evaluation": 600.0, "tables": 12.0},
           "wall_total_s": 4212.0, "recorded_training_s": 6840.0, "trainings": 30,
           "recorded_evaluation_s": 1080.0, "evaluations": 90,
           "utilisation": {"trainings": 0.95, "evaluation": 0.9, "trainings_and_evaluation": None}}
    (tmp_path / "results").mkdir()
    (tmp_path / "results" / "t.json").write_text(json.dumps(rec))
    monkeypatch.setattr(docs_tables.common, "ROOT", tmp_path)
    out = docs_tables.wall_table("results/t.json")
    assert "| trainings | 1h 00m 00s | 1.90 (30 runs) | 95% |" in out
    assert "| evaluation (Ray tasks) | 0h 10m 00s | 0.30 (90 files) | 90% |" in out
    assert "| **all** | **1h 10m 12s** | 2.20 | **-** |" in out
    del rec["recorded_evaluation_s"]
    (tmp_path / "results" / "t.json").write_text(json.dumps(rec))
    with pytest.raises(docs_tables.TableError, match="recorded_evaluation_s"):
        docs_tables.wall_table("results/t.json")


def test_every_method_has_a_display_name_and_a_row_in_the_methods_page():
    from amot_mj.policies import METHODS
    from amot_mj.policies.diagnostic import DIAGNOSTICS
    from amot_mj.policies.names import NAMES

    assert set(METHODS) <= set(NAMES)
    page = (Path(__file__).resolve().parents[1] / "docs" / "methods.md").read_text()
    for name in set(METHODS) - set(DIAGNOSTICS):
        assert f"| `{name}` |" in page, name


def test_the_fixed_camera_table_says_who_is_below_and_who_is_level(tmp_path, monkeypatch):
    res = tmp_path / "results" / "s" / "fixed"
    res.mkdir(parents=True)
    cell = lambda mean, d, lo, hi: {"mean": mean, "diff": [d, lo, hi]}  # noqa: E731
    presets = {"n4m5": {"fixed": 66.0, "episodes": 50, "methods": {
                   "greedy": cell(70.0, 4.0, 3.0, 5.0), "maddpg": cell(65.0, -1.0, -2.0, 0.5)}},
               "n6m6": {"fixed": 76.0, "episodes": 50, "methods": {
                   "greedy": cell(80.0, 4.0, 3.0, 5.0), "maddpg": cell(73.0, -3.0, -5.0, -1.0)}}}
    (res / "paired.json").write_text(json.dumps({"presets": presets}))
    monkeypatch.setattr(docs_tables.common, "ROOT", tmp_path)
    out = docs_tables.fixed_table("s")
    assert "| preset | Fixed cameras | Greedy | MADDPG |" in out
    assert "| n6m6 | 76.00 | 80.00 (+4.00 [+3.00, +5.00]) | 73.00 (-3.00 [-5.00, -1.00]) |" in out
    assert "interval under 0): MADDPG on n6m6. Level with them (interval across 0): MADDPG on n4m5." \
        in out


def _floor_module(name):
    spec = importlib.util.spec_from_file_location(name, ROOT / "scripts" / "floor.py")
    floor = importlib.util.module_from_spec(spec)
    sys.modules[name] = floor  # its dataclass looks its module up
    spec.loader.exec_module(floor)
    return floor


def _write_eval(results, name, seeds, scores):
    (results / "eval").mkdir(parents=True, exist_ok=True)
    (results / "eval" / name).write_text(json.dumps(
        {"method": name.split("_n4m5")[0], "preset": "n4m5", "seeds": seeds,
         "split": "evaluation", "per_episode": {"vdm2c": scores}}))


def test_floor_script_reads_the_reports_files_and_refuses_unpaired_seeds(tmp_path):
    floor = _floor_module("floor")
    from amot_mj.errors import UsageError
    from amot_mj.sweep import MethodSpec, SweepSpec

    spec = SweepSpec("s", ["n4m5"], [0], {m: MethodSpec(1) for m in ("hrl", "hrl_bc")})
    _write_eval(tmp_path, "hrl_n4m5_seed0.json", [10, 11], [0.5, 0.7])
    _write_eval(tmp_path, "hrl_bc_n4m5_seed0.json", [10, 11], [0.1, 0.3])
    for m in ("greedy", "scripted", "oracle"):
        _write_eval(tmp_path, f"{m}_n4m5.json", [10, 11], [0.2, 0.2])
    _write_eval(tmp_path, "hrl-oracle-assign_n4m5_seed0.json", [10, 11], [0.9, 0.9])
    evals, seeds = floor.read_evals(spec, tmp_path)
    assert seeds == {"n4m5": (10, 11)}
    assert set(evals["n4m5"]) == {"hrl", "hrl_bc", "greedy", "scripted", "oracle"}
    assert evals["n4m5"]["hrl_bc"][0].tolist() == pytest.approx([10.0, 30.0])
    assert evals["n4m5"]["greedy"][None].tolist() == pytest.approx([20.0, 20.0])
    _write_eval(tmp_path, "oracle_n4m5.json", [20, 21], [0.5, 0.5])
    with pytest.raises(UsageError, match="different seeds"):
        floor.read_evals(spec, tmp_path)
    (tmp_path / "eval" / "oracle_n4m5.json").unlink()
    with pytest.raises(Exception, match="oracle_n4m5.json"):
        floor.read_evals(spec, tmp_path)


def test_floor_script_end_to_end_on_two_episodes(tmp_path):
    floor = _floor_module("floor_e2e")
    from amot_mj.config import load_config
    from amot_mj.evaluate import evaluate
    from amot_mj.sweep import SweepSpec

    spec = SweepSpec("s", ["n4m5"], [0], {})
    _write_eval(tmp_path, "greedy_n4m5.json", [1_000_000, 1_000_001], [0.9, 0.8])
    for m in ("scripted", "oracle"):
        _write_eval(tmp_path, f"{m}_n4m5.json", [1_000_000, 1_000_001], [0.5, 0.5])
    out = floor.compare(spec, tmp_path, progress=False)
    fixed = evaluate(load_config("n4m5"), "fixed", 2, 1_000_000, progress=False)["per_episode"]
    want = 100 * sum(fixed["vdm2c"]) / 2
    row = json.loads((tmp_path / "fixed" / "paired.json").read_text())["presets"]["n4m5"]
    assert row == out["presets"]["n4m5"] and row["fixed"] == pytest.approx(want)
    assert row["methods"]["greedy"]["diff"][0] == pytest.approx(85.0 - want)
    assert (tmp_path / "fixed" / "fixed_n4m5.json").is_file()
