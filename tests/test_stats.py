"""Known answers for the statistics behind Table I: the paired BCa interval, the hierarchical
bootstrap over seeds and episodes, rliable's aggregates, the marl-eval export (its steps the
whole budgets, its steps the validation checks), and seed choice from validation only (the
frozen protocol: test_protocol.py)."""

import json
from pathlib import Path

import numpy as np
import pytest

from amot_mj.report import best_seeds, paired_ci
from amot_mj.stats import aggregates, hierarchical_paired, marl_eval_json, scores_from_marl_eval


def test_paired_ci_is_scipys_bca_interval():
    from scipy.stats import bootstrap

    diff = np.random.default_rng(7).normal(1.5, 2.0, 40)
    mean, low, high = paired_ci(diff)
    ci = bootstrap((diff,), np.mean, n_resamples=10_000, confidence_level=0.95, method="BCa",
                   random_state=0).confidence_interval
    assert mean == pytest.approx(diff.mean())
    assert (low, high) == (pytest.approx(ci.low), pytest.approx(ci.high))


def test_paired_ci_matches_the_normal_interval_on_a_large_sample():
    diff = np.random.default_rng(3).normal(0.0, 1.0, 2000)
    mean, low, high = paired_ci(diff)
    half = 1.96 * diff.std(ddof=1) / np.sqrt(len(diff))
    assert high - mean == pytest.approx(half, rel=0.1)
    assert mean - low == pytest.approx(half, rel=0.1)


def synthetic(rng, seeds=5, episodes=50, sigma_seed=1.0, sigma_ep=1.0, delta=1.0):
    """Two methods on shared episodes: a seed effect per training run, an episode effect shared
    by both methods (cancelled by the pairing), and noise."""
    shared = rng.normal(0, 3.0, episodes)
    a = delta + rng.normal(0, sigma_seed, (seeds, 1)) + shared + rng.normal(0, sigma_ep,
                                                                           (seeds, episodes))
    b = rng.normal(0, sigma_seed, (seeds, 1)) + shared + rng.normal(0, sigma_ep, (seeds, episodes))
    return a, b


def test_hierarchical_interval_has_the_known_width():
    """With seed variance s^2 and S seeds per method, the difference of means has standard error
    about sqrt(2 s^2 / S + 2 e^2 / (S E)); the interval is about +-1.96 of it (the bootstrap over
    5 seeds shrinks it by sqrt(4/5), which the bound allows)."""
    rng = np.random.default_rng(0)
    widths = []
    for _ in range(40):
        a, b = synthetic(rng, sigma_seed=2.0, sigma_ep=1.0)
        _, low, high = hierarchical_paired(a, b, reps=4000)
        widths.append(high - low)
    se = np.sqrt(2 * 4.0 / 5 + 2 * 1.0 / (5 * 50))
    assert np.mean(widths) == pytest.approx(2 * 1.96 * se * np.sqrt(4 / 5), rel=0.2)


def test_hierarchical_interval_covers_the_true_difference():
    rng = np.random.default_rng(1)
    hits = 0
    trials = 150
    for _ in range(trials):
        a, b = synthetic(rng, seeds=8, sigma_seed=1.5)
        _, low, high = hierarchical_paired(a, b, reps=2000)
        hits += low <= 1.0 <= high
    assert 0.82 <= hits / trials <= 0.99


def test_resampling_episodes_alone_would_be_too_narrow():
    """The failure the hierarchical bootstrap fixes: with a large seed variance, an interval
    over episodes of the seed-averaged scores misses the truth far more often than 5%."""
    rng = np.random.default_rng(2)
    ours = episodes_only = 0
    for _ in range(100):
        a, b = synthetic(rng, seeds=5, sigma_seed=2.0, sigma_ep=0.5)
        _, lo, hi = hierarchical_paired(a, b, reps=2000)
        ours += lo <= 1.0 <= hi
        _, lo, hi = paired_ci(a.mean(0) - b.mean(0))
        episodes_only += lo <= 1.0 <= hi
    assert ours >= 80 and episodes_only <= 40


def test_one_seed_rows_and_shape_checks():
    a = np.arange(10.0)[None] + 1.0
    mean, low, high = hierarchical_paired(a, np.arange(10.0)[None])
    assert (mean, low, high) == pytest.approx((1.0, 1.0, 1.0))  # a constant difference
    with pytest.raises(ValueError, match="same episodes"):
        hierarchical_paired(np.zeros((2, 5)), np.zeros((2, 6)))


def test_rliable_aggregates_and_probability_of_improvement():
    rng = np.random.default_rng(0)
    good = 80 + rng.normal(0, 1, (5, 5))
    bad = 70 + rng.normal(0, 1, (5, 5))
    agg = aggregates({"hrl": good, "mappo": bad}, reference="hrl", reps=1000)
    mean, low, high = agg["hrl"]["mean"]
    assert mean == pytest.approx(good.mean()) and low < mean < high
    assert agg["mappo"]["iqm"][0] == pytest.approx(70, abs=1.0)
    assert agg["poi"]["mappo"][0] == pytest.approx(1.0)  # every run of hrl above every mappo run
    tie = aggregates({"hrl": good, "same": good.copy()}, reference="hrl", reps=1000)
    assert tie["poi"]["same"][0] == pytest.approx(0.5)


def evals_for(rng, methods=("hrl", "mappo"), presets=("n4m5", "n6m5"), seeds=(0, 1, 2)):
    out = {}
    for m in methods:
        for p in presets:
            for s in seeds:
                per = rng.uniform(0.5, 0.9, 4)
                out[(m, p, s)] = {"per_episode": {"vdm2c": per.tolist()},
                                  "vdm2c": {"mean": 100 * per.mean()}}
    out[("greedy", "n4m5", None)] = out[("greedy", "n6m5", None)] = {
        "per_episode": {"vdm2c": [0.5, 0.6, 0.7, 0.8]}, "vdm2c": {"mean": 65.0}}
    return out


def test_marl_eval_export_loads_back_into_rliable(tmp_path):
    from rliable import library, metrics

    evals = evals_for(np.random.default_rng(0))
    f = tmp_path / "marl_eval.json"
    f.write_text(json.dumps(marl_eval_json(evals, steps={("hrl", "n4m5", 0): 1234})))
    data = json.loads(f.read_text())
    run = data["amot_mj"]["n4m5"]["hrl"]["run_0"]
    assert run["step_0"]["step_count"] == 1234
    assert run["absolute_metrics"]["vdm2c"] == pytest.approx(
        [100 * v for v in evals[("hrl", "n4m5", 0)]["per_episode"]["vdm2c"]])
    scores = scores_from_marl_eval(data)
    assert scores["hrl"].shape == (3, 2) and scores["greedy"].shape == (1, 2)
    assert scores["mappo"][1, 1] == pytest.approx(evals[("mappo", "n6m5", 1)]["vdm2c"]["mean"])
    point, ci = library.get_interval_estimates(
        {m: v for m, v in scores.items() if m != "greedy"}, metrics.aggregate_iqm, reps=200)
    assert np.ravel(ci["hrl"]).shape == (2,) and point["hrl"] == pytest.approx(
        metrics.aggregate_iqm(scores["hrl"]))


def test_best_seeds_read_validation_only(tmp_path):
    from amot_mj.sweep import MethodSpec, SweepSpec

    spec = SweepSpec("s", ["n4m5"], [0, 1, 2], {m: MethodSpec(1) for m in ("hrl", "mappo")})
    rng = np.random.default_rng(0)
    for split in ("val", "eval", "test"):
        (tmp_path / split).mkdir()
        for m in spec.methods:
            for s in spec.seeds:
                (tmp_path / split / f"{m}_n4m5_seed{s}.json").write_text(json.dumps(
                    {"vdm2c": {"mean": float(rng.uniform(50, 90))}}))
    chosen = best_seeds(spec, tmp_path)
    for split in ("eval", "test"):  # evaluation and test scores may say anything
        for f in (tmp_path / split).glob("*.json"):
            f.write_text(json.dumps({"vdm2c": {"mean": float(rng.uniform(0, 100))}}))
    assert best_seeds(spec, tmp_path) == chosen
    val = {s: json.loads((tmp_path / "val" / f"hrl_n4m5_seed{s}.json").read_text())
           for s in spec.seeds}
    assert chosen[("hrl", "n4m5")] == max(val, key=lambda s: val[s]["vdm2c"]["mean"])


def test_a_test_report_takes_the_diagnostics_from_the_development_split(tmp_path):
    """On a test-split report the diagnostic rows (evaluated on the development split only) and
    the shipped executors' comparison come from the development split; Table I, the paired
    table and the reading's inputs from the test split."""
    from amot_mj.report import tables

    rng = np.random.default_rng(1)
    from amot_mj.sweep import MethodSpec, SweepSpec

    spec = SweepSpec("s", ["n4m5", "n6m5"], [0, 1, 2], {m: MethodSpec(1) for m in ("hrl", "mappo")})
    test, dev = evals_for(rng), evals_for(rng)
    for r in (*test.values(), *dev.values()):
        r["episodes"] = 4
    for p in spec.presets:
        for s in spec.seeds:
            dev[("hrl-oracle-assign", p, s)] = {"per_episode": {"vdm2c": [0.9, 0.8, 0.7, 0.6]},
                                                "vdm2c": {"mean": 75.0}, "episodes": 4}
        dev[("scripted-oracle-assign", p, None)] = {"per_episode": {"vdm2c": [0.7, 0.6, 0.5, 0.4]},
                                                    "vdm2c": {"mean": 55.0}, "episodes": 4}
    shipped = {("hrl", p): 1 for p in spec.presets} | {("mappo", p): 0 for p in spec.presets}
    tables(spec, test, tmp_path, shipped=shipped, dev=dev, split="test")
    out = json.loads((tmp_path / "table1.json").read_text())
    assert out["split"] == "test"
    r = out["results"]["n4m5"]
    assert r["diagnostics"]["hrl-oracle-assign"]["mean"] == pytest.approx(75.0)
    assert r["shipped_executors_minus_scripted"] == pytest.approx([20.0, 20.0, 20.0])
    assert r["hrl"]["mean"] == pytest.approx(np.mean([test[("hrl", "n4m5", s)]["vdm2c"]["mean"]
                                                      for s in spec.seeds]))
    assert r["development"]["hrl"] == pytest.approx(np.mean(
        [dev[("hrl", "n4m5", s)]["vdm2c"]["mean"] for s in spec.seeds]))
    assert set(r["paired"]) == {"greedy", "mappo"}


def _synthetic_runs(progress: Path, spec, jobs, curve: bool = True) -> dict:
    """Each job's files under ``progress`` as its training writes them: summary.json with its
    control steps (demonstrations included) and, with ``curve``, validation.csv with a check
    every 200 control steps of its own and one at its end. Returns {key: (before, own)}."""
    from amot_mj.config import load_config
    from amot_mj.sweep.jobs import _sb3_rounded

    steps = {}
    for j in jobs:
        s = j.settings
        if j.trainer == "executor":
            own = _sb3_rounded(j.total_steps, s) + s.bc_steps
        elif j.trainer == "coordinator":
            own = (_sb3_rounded(j.total_steps, s) + s.bc_decisions) * \
                load_config(s.preset).coordinator_period
        else:
            own = j.total_steps
        folder = progress / j.key
        folder.mkdir(parents=True)
        (folder / "summary.json").write_text(json.dumps({"num_timesteps": j.total_steps,
                                                         "env_steps": own}))
        if curve and j.trainer != "executor":
            first = getattr(s, "bc_steps", 0)  # a clone's first check: after its demonstrations
            checks = sorted({*range(first, own, 200), own})
            (folder / "validation.csv").write_text("env_steps,val_vdm2c\n" + "".join(
                f"{n},{0.5 + n / (10 * own)!r}\n" for n in checks))
        steps[j.key] = own
    return steps


def test_the_export_counts_whole_budgets_and_carries_every_validation_check(tmp_path):
    """Every trained run's last step is its method's whole budget (a hierarchy's executors'
    steps, demonstrations included, plus its coordinator's; MAPPO + imitation's cloned steps),
    the sweep's planned budget; each validation check is a step, in order; where a run has no
    validation file, its one step is its whole budget."""
    from amot_mj.report import marl_eval_export
    from amot_mj.sweep import load_sweep, plan

    spec = load_sweep(Path(__file__).resolve().parents[1] / "sweeps" / "smoke.yaml")
    choice = {f"{m}/*": {"trial": 0, "args": {}} for m in ("hrl", "mappo")}
    jobs = plan(spec, tmp_path / "runs", choice)
    progress = tmp_path / "res" / "progress"
    own = _synthetic_runs(progress, spec, jobs)
    per = [0.25, 0.5, 0.75]
    evals = {(m, p, s): {"per_episode": {"vdm2c": per}} for p in spec.presets
             for m in spec.methods for s in spec.seeds}
    evals.update({("greedy", p, None): {"per_episode": {"vdm2c": per}} for p in spec.presets})
    data = marl_eval_export(evals, progress)["amot_mj"]
    budgets = {j.key: j.budget for j in jobs if j.budget is not None}
    run_names = {"hrl": "coordinator_{p}", "mappo": "mappo_{p}", "mappo_bc": "mappo_bc_{p}"}
    for p in spec.presets:
        assert len({budgets[f"seed0/{n.format(p=p)}"] for n in run_names.values()}) == 1
        for s in spec.seeds:
            ex = sum(v for k, v in own.items() if k.startswith(f"seed{s}/executors/"))
            for m, name in run_names.items():
                key = f"seed{s}/{name.format(p=p)}"
                run = data[p][m][f"run_{s}"]
                counts = [run[f"step_{i}"]["step_count"] for i in range(len(run) - 1)]
                assert counts[-1] == budgets[key], (key, counts[-1], budgets[key])
                assert counts == sorted(set(counts)) and len(counts) >= 2, key
                rows = (progress / key / "validation.csv").read_text().splitlines()[1:]
                assert len(counts) == len(rows)  # every check is a step, no other step
                if m == "hrl":  # its curve starts after its executors' whole budget
                    assert ex > 0 and counts[0] == ex
                assert run["absolute_metrics"]["vdm2c"] == pytest.approx([25, 50, 75])
    assert data["n4m5"]["greedy"]["run_0"]["step_0"]["step_count"] == 0
    for f in progress.rglob("validation.csv"):
        f.unlink()
    flat = marl_eval_export(evals, progress)["amot_mj"]
    run = flat["n6m5"]["hrl"]["run_1"]
    assert set(run) == {"step_0", "absolute_metrics"}
    assert run["step_0"]["step_count"] == budgets["seed1/coordinator_n6m5"]


def test_the_committed_marl_eval_export_matches_table_one():
    """The shipped export of the parity sweep loads with rliable unchanged, and each method's
    per-seed scores are Table I's seed means (the same runs, the same test episodes)."""
    from rliable import library, metrics

    root = Path(__file__).resolve().parents[1]
    export, table = root / "results/table1/marl_eval.json", root / "results/table1/table1.json"
    if not (export.is_file() and table.is_file()):
        pytest.skip("the parity sweep's report has not been committed")
    data, t1 = json.loads(export.read_text()), json.loads(table.read_text())
    presets = sorted(data["amot_mj"])
    assert presets == sorted(t1["results"])
    scores = scores_from_marl_eval(data)
    for p in presets:  # the one evaluation is both the last step's and the absolute metrics
        for method, runs in data["amot_mj"][p].items():
            for name, run in runs.items():
                last = {k: v for k, v in run["step_0"].items() if k != "step_count"}
                assert last == run["absolute_metrics"], (p, method, name)
    for method in ("hrl", "hrl_bc", "mappo", "mappo_bc", "maddpg"):
        assert scores[method].shape == (5, len(presets)), method
        for j, p in enumerate(presets):
            assert scores[method][:, j] == pytest.approx(t1["results"][p][method]["seed_means"])
    point, ci = library.get_interval_estimates(
        {m: scores[m] for m in ("hrl", "mappo")}, metrics.aggregate_mean, reps=200)
    lo, hi = np.ravel(ci["hrl"])
    assert lo <= point["hrl"] <= hi
