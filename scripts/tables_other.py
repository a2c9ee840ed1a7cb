"""The reconstruction, ablation, benchmark and time tables, for `scripts/docs_tables.py`."""

from __future__ import annotations

import tables_common as common
from tables_common import TableError, _ci, _columns, _get, _read, _table
from tables_sweep import Sweep

from amot_mj.policies.names import NAMES
from amot_mj.text import plural

# ---------------------------------------------------------------- reconstruction, ablations

def reconstruction_table() -> str:
    """The shipped policies of the open presets on every preset (occluder presets: a transfer):
    VDM2C / RMSE / within 0.5 m over validation episodes (results/reconstruction/*.json)."""
    cells, order = {}, []
    for f in sorted((common.ROOT / "results" / "reconstruction").glob("*.json")):
        d = _read(str(f.relative_to(common.ROOT)))
        for r in _get(d, ("results",), f.name):
            p = r["preset"]
            order += [p] if p not in order else []
            cells.setdefault(p, {})[r["method"]] = (
                f"{r['vdm2c']['mean']:.2f} / {r['rmse']['mean']:.3f} / {r['within']['mean']:.1f}")
    presets = sorted(order, key=lambda p: (p.replace("-occ", ""), p))
    cols = _columns(cells)
    rows = [[p] + [cells[p].get(m, "") for m in cols] for p in presets]
    return _table(["preset: VDM2C / RMSE (m) / within 0.5 m (%)"]
                  + [NAMES.get(m, m) for m in cols], rows)


def centres_table() -> str:
    d = _read("results/recipe_development/centres.json")
    rows = []
    for p, r in _get(d, ("presets",), "centres.json").items():
        mean, mid = r["mean"], r["midrange"]
        rows.append([p, f"{mean['vdm2c']:.2f} / {mid['vdm2c']:.2f}",
                     f"{mean['executor_reward']:.3f} / {mid['executor_reward']:.3f}",
                     f"{mean['assigned_covered']:.1f} / {mid['assigned_covered']:.1f}"])
    return (f"{plural(d.get('episodes', '?'), d.get('split', '') + ' episode')} per preset, the Oracle's "
            "assignment.\n\n" + _table(
                ["preset", "VDM2C mean / midrange", "eq. 3-5 reward mean / midrange",
                 "assigned pairs covered (%) mean / midrange"], rows))


def paired_table(files: dict[str, str]) -> str:
    """Rows ``label: results/recipe_development/paired/<file>.json``: A minus B per preset."""
    rows, presets, meta = [], None, None
    for label, stem in files.items():
        rel = f"results/recipe_development/paired/{stem}.json"
        d = _read(rel)
        res = _get(d, ("presets",), rel)
        presets = presets or list(res)
        meta = meta or d
        rows.append([label] + [_ci(_get(res, (p, "diff"), rel)) for p in presets])
    caption = (f"A minus `{meta['b']}`, paired on {plural(meta['episodes'], meta['split'] + ' episode')} "
               f"(seeds from {meta['first_seed']:,}): mean [95% BCa bootstrap CI].")
    return caption + "\n\n" + _table(["A"] + presets, rows)


def maddpg_diagnosis_table() -> str:
    """MADDPG's factors one at a time (results/maddpg_diagnosis/summary.json, written by
    scripts/maddpg_diagnosis.py): each run's best and final checkpoint on the development split,
    the step of its best validation and its validation curve's spread over the second half."""
    rel = "results/maddpg_diagnosis/summary.json"
    d = _read(rel)
    runs, g = _get(d, ("runs",), rel), _get(d, ("greedy", "dev"), rel)
    rows, seen = [], set()
    for factor, f in _get(d, ("factors",), rel).items():
        for v, name in zip(f["values"], f["runs"], strict=True):
            if name not in runs or (name == "base" and name in seen):
                continue
            seen.add(name)
            r = runs[name]
            label = (f"{factor}: {f['setting']} = {v:g}" if name != "base" else "**baseline**: "
                     + ", ".join(f"{g['setting']} {d['baseline'][g['setting']]:g}"
                                 for g in d["factors"].values()))
            rows.append([label] + [f"{r[k]['mean']:.2f} ± {r[k]['std']:.2f}" for k in ("best", "final")]
                        + [_pm(r[k][c]) for c in ("minus_greedy", "minus_base") for k in ("best", "final")]
                        + [f"{r['best_step']:,}", f"{r['val_second_half_std']:.2f}"])
    missing = d.get("missing") or []
    note = (f" Not yet run: {', '.join(f'`{m}`' for m in missing)}." if missing else "")
    return (f"VDM2C mean ± std over {plural(d['dev_episodes'], d['dev_split'] + ' episode')} "
            f"(seeds from {g['seeds'][0]:,}; Greedy {g['mean']:.2f} ± {g['std']:.2f}), and each "
            "checkpoint minus Greedy and minus the baseline's best checkpoint, paired on the same "
            f"episodes (mean ± standard error); {d['preset']}, {d['total_steps']:,} control "
            f"steps, training seed {d['seed']}, validation every {plural(d['eval_every'], 'step', fmt=',')} on "
            f"{plural(d['val_episodes'], 'validation episode')}." + note + "\n\n" + _table(
                ["run", "best checkpoint", "final checkpoint", "best − Greedy", "final − Greedy",
                 "best − baseline", "final − baseline", "best at step",
                 "validation std, 2nd half"], rows))


def _pm(cell: dict) -> str:
    return f"{cell['mean']:+.2f} ± {cell['se']:.2f}"


PAIRED_MIDRANGE = {
    "`midrange-oracle-assign` (the midrange tracker itself)": "s5_midrange_tracker",
    "executors: clone the midrange tracker + PPO 30k": "s5_exec_mid_cov0",
    "the same with `--cover-bonus 10`": "s5_exec_mid_cov10",
    "executors: clone the mean tracker + PPO 30k with `--cover-bonus 1`": "s5_exec_cov1"}
PAIRED_CLONE = {
    "clone the tracker (20k demos, 20 epochs) + PPO 130k, lr 3e-4": "exec_bc_lr3e-4_vs_scripted",
    "the same, PPO lr 1e-4": "exec_bc_lr1e-4_vs_scripted",
    "clone the tracker (20k demos, 100 epochs) + PPO 30k": "exec_bc100_vs_scripted",
    "clone (100 epochs) + PPO 60k, `--alpha 0.8`": "s4_alpha08",
    "clone (100 epochs) + PPO 30k, `--alpha 0.8`": "s4_alpha08_30k"}


# ---------------------------------------------------------------- benchmarks

COPIES = 8  # the copies of the batched rows (scripts/bench.py)


def bench_table(rel: str) -> str:
    """A markdown table of one ``scripts/bench.py --json`` result (env, threads or train)."""
    res = {k: v for k, v in _read(rel).items() if not k.startswith("_")}  # "_threads": settings
    first = next(iter(next(iter(res.values())).values()))
    if "ratio" in first:
        head = ["environment", "preset", "env steps/s", "floor steps/s",
                "ratio (env time / floor time)"]
        iqr = "ratio_iqr" in first
        head += ["IQR of the pairs' ratios"] if iqr else []
        rows = [[name, p, f"{r['steps_per_s']:.0f}", f"{r['floor_steps_per_s']:.0f}",
                 f"{r['ratio']:.2f}"] + (["{:.2f}-{:.2f}".format(*r["ratio_iqr"])] if iqr else [])
                for name, rs in res.items() for p, r in rs.items()]
    elif "serial_us_per_step" in first:
        head = [f"physics of {COPIES} copies", "preset", "serial (us per step)",
                "helper thread + this one (us)", "speed-up"]
        rows = [[name, p, f"{r['serial_us_per_step']:.0f}", f"{r['threads_us_per_step']:.0f}",
                 f"{r['speedup']:.2f}"] for name, rs in res.items() for p, r in rs.items()]
    else:
        head = ["trainer", "copies stepped", "steps/s", "speed-up", "env stepping", "inference",
                "updates", "same curve"]
        rows = [[name, label, f"{r['steps_per_s']:.0f}", f"{r['speedup']:.2f}",
                 f"{r['env_share']:.0%}", f"{r['inference_share']:.0%}",
                 f"{r['updates_share']:.0%}", "yes" if r["same_curve"] else "NO"]
                for name, rs in res.items() for label, r in rs.items()]
    return _table(head, rows)


def sensing_table(rel: str = "results/bench_sensing_n6m6.json") -> str:
    res = _read(rel)
    rows = [[name, f"{r['steps_per_s']:,.0f}", f"{r['ratio_to_floor']:.2f}",
             f"{r['ratio_to_plain_env']:.2f}"] for name, r in res.items()]
    return _table(["MultiCameraEnv", "steps/s", "/ its floor", "/ plain env"], rows)


def time_table(sweep: str) -> str:
    """A sweep's recorded time: every training's own wall seconds from ``manifest.json``,
    grouped (the search with its trials' executors, the executors, each method's main runs),
    and every evaluation's from the evaluation JSON of each split (cached ones included)."""
    rel = f"results/{sweep}/manifest.json"
    runs = _get(_read(rel), ("runs",), rel)
    groups: dict[str, list[float]] = {}
    presets = set(Sweep(sweep).load()["results"])
    for r in runs:
        key, wall = r["key"], r.get("wall_s")
        if not isinstance(wall, (int, float)):
            raise TableError(f"{rel}: {key} has no recorded wall_s (not finished): finish the "
                             "sweep first")
        if key.startswith("search/"):
            group = "search on record (every trial, with the hierarchy's own executors)"
        elif "/executors/" in key:
            group = "executors (7 per training seed)"
        else:
            name = key.split("/", 1)[1].rsplit("_", 1)[0] if key.rsplit("_", 1)[-1] in presets \
                else key.split("/", 1)[1]
            group = {"coordinator": "Ours (HRL): coordinators",
                     "coordinator_bc": "HRL + imitation: coordinators"}.get(
                         name, NAMES.get(name, name))
        groups.setdefault(group, []).append(float(wall))
    rows = [[g, str(len(v)), f"{sum(v) / 3600:.2f}"] for g, v in groups.items()]
    total = sum(sum(v) for v in groups.values())
    rows.append(["**training, all**", str(sum(len(v) for v in groups.values())),
                 f"**{total / 3600:.2f}**"])
    for split, what in (("val", "validation"), ("eval", "development evaluation"),
                        ("test", "test")):
        files = sorted((common.ROOT / "results" / sweep / split).glob("*.json"))
        walls = [_get(_read(f"results/{sweep}/{split}/{f.name}"), ("wall_s",),
                      f"results/{sweep}/{split}/{f.name}") for f in files]
        if files:
            rows.append([f"evaluation: {what}", str(len(files)), f"{sum(walls) / 3600:.2f}"])
    earlier = sorted(p.name for p in (common.ROOT / "results" / sweep).glob("search_round*")
                     if p.is_dir())
    untimed = (" The trainings of the earlier search "
               + ("rounds" if len(earlier) > 1 else "round") + " in "
               + ", ".join(f"`results/{sweep}/{e}/`" for e in earlier)
               + " were not timed and are not in these figures.") if earlier else ""
    return (f"Recorded time of `sweeps/{sweep}.yaml`: each task's own wall time (one core each), "
            f"summed, from `manifest.json` and the evaluation files.{untimed}\n\n"
            + _table(["what", "runs", "core-hours"], rows))


def wall_table(rel: str) -> str:
    """One sweep invocation's wall time from its ``timing.json`` (`amot_mj.sweep.timing`): each
    phase's wall seconds, the recorded task time in it and the cores' utilisation."""
    d = _read(rel)
    wall, util = _get(d, ("wall_s",), rel), _get(d, ("utilisation",), rel)
    if not (isinstance(wall, dict) and isinstance(util, dict)):
        raise TableError(f"{rel}: wall_s and utilisation must be objects; rerun the sweep")
    cores = _get(d, ("cores",), rel)
    train_s, n_train, eval_s, n_eval, total = (_get(d, (k,), rel) for k in (
        "recorded_training_s", "trainings", "recorded_evaluation_s", "evaluations",
        "wall_total_s"))

    def pct(v):
        return "-" if v is None else f"{100 * v:.0f}%"

    def hms(s):
        return f"{int(s) // 3600}h {int(s) % 3600 // 60:02d}m {int(s) % 60:02d}s"

    rows = [["trainings", hms(wall.get("trainings", 0.0)),
             f"{train_s / 3600:.2f} ({plural(n_train, 'run')})",
             pct(util.get("trainings"))],
            ["evaluation (Ray tasks)", hms(wall.get("evaluation", 0.0)),
             f"{eval_s / 3600:.2f} ({plural(n_eval, 'file')})",
             pct(util.get("evaluation"))],
            ["tables and figures (driver)", hms(wall.get("tables", 0.0)), "-", "-"],
            ["**all**", f"**{hms(total)}**", f"{(train_s + eval_s) / 3600:.2f}",
             f"**{pct(util.get('trainings_and_evaluation'))}**"]]
    return (f"Wall time of one uninterrupted invocation on {plural(cores, 'core')} (`{rel}`); utilisation "
            "is the recorded task time divided by wall time x cores.\n\n"
            + _table(["phase", "wall time", "recorded task time (core-h)", "utilisation"], rows))


def repeat_table(rels: list[str]) -> str:
    """The same ``amot-mj bench`` run several times in a row: each row's ratio per run, the
    spread (largest / smallest - 1) and the largest distance from the runs' mean."""
    runs = [{k: v for k, v in _read(rel).items() if not k.startswith("_")} for rel in rels]
    rows = []
    for name, per in runs[0].items():
        for preset in per:
            r = [run[name][preset]["ratio"] for run in runs]
            mean = sum(r) / len(r)
            rows.append([name, preset, *(f"{x:.3f}" for x in r), f"{max(r) / min(r) - 1:.1%}",
                         f"±{max(abs(x / mean - 1) for x in r):.1%}"])
    return _table(["environment", "preset", *(f"run {i + 1}" for i in range(len(runs))),
                   "spread", "from the mean"], rows)


def against_table(rel: str) -> str:
    """``scripts/bench_commits.py --json``: each env's ratio to its floor in every round, for
    this checkout and for the commit it was compared with, and the ratio of their medians."""
    d = _read(rel)
    other = _get(d, ("against",), rel)
    rows = [[name, preset, " ".join(f"{x:.3f}" for x in r["rounds"]["this"]),
             " ".join(f"{x:.3f}" for x in r["rounds"][other]), f"{r['this_over_against']:.3f}",
             f"{r['speed_this_over_against']:.3f}" if "speed_this_over_against" in r else "-"]
            for name, per in _get(d, ("results",), rel).items() for preset, r in per.items()]
    return _table(["environment", "preset", "ratio to floor, World", f"at {other}",
                   "World / before (ratio)", "steps/s, World / before"], rows)


def instructions_table(rel: str) -> str:
    """``scripts/count_instructions.py --json``: user-space instructions per control step of each
    workload, this checkout against the commit it was compared with."""
    d = _read(rel)
    other = _get(d, ("against",), rel)
    rows = [[name, f"{r['this']:,.0f}", f"{r[other]:,.0f}", f"{r['this_over_against']:.3f}"]
            for name, r in _get(d, ("instructions_per_step",), rel).items()]
    return _table(["workload", "instructions per step, this checkout", f"at {other}",
                   "this / before"], rows)


def world_table(rel: str) -> str:
    """``amot-mj bench --world --json``: one World against single worlds and single envs."""
    rows = [[name, preset, f"{r['world_steps_per_s']:.0f}", f"{r['single_worlds_steps_per_s']:.0f}",
             f"{r['single_envs_steps_per_s']:.0f}",
             "{:.2f} [{:.2f}-{:.2f}]".format(r["speedup"], *r["speedup_iqr"]),
             "{:.2f} [{:.2f}-{:.2f}]".format(r["speedup_over_envs"], *r["speedup_over_envs_iqr"])]
            for name, per in _read(rel).items() if not name.startswith("_")
            for preset, r in per.items()]
    return _table(["batch", "preset", "World (world-steps/s)", "single worlds", "single envs",
                   "World / single worlds", "World / single envs"], rows)


def generalist_rates_table(rel: str) -> str:
    """``scripts/bench_generalists.py --json``: each MAPPO generalist variant's speed, over the
    first variant's, and the core-hours of one seed's budget at that speed."""
    d = _read(rel)
    rows = [[r["variant"], ", ".join(f"{k} {v}" for k, v in r["fields"].items()),
             f"{r['steps_per_s']:.0f}", f"{r['speedup']:.2f}", f"{r['budget_core_hours']:.1f}"]
            for r in _get(d, ("rows",), rel)]
    steps = plural(d["steps"], "control step", fmt=",")
    return (f"Control steps per second over {d['layouts']}, {steps} a run, the median of "
            f"{plural(d['rounds'], 'round')}; the budget is "
            f"{plural(d['budget'], 'control step', fmt=',')}.\n\n"
            + _table(["variant", "settings", "control steps / s", "speed-up",
                      "one seed's budget (core-hours)"], rows))


def refusals_summary(rel: str = "results/bench_refusals.json") -> str:
    """One sentence on the timed refusals (`scripts/bench_refusals.py`): how many were within
    the limits, the extremes, which were not, and when and how it was measured."""
    d = _read(rel)
    s, lim = d["summary"], d["limits"]
    missed = s["not_refused"] + s["over_limits"]
    when = d.get("date", "date not recorded")
    load = f", load average {d['load'][0]:.2f}" if d.get("load") else ""
    return (f"{s['ok']} of {plural(s['cases'], 'case')} were refused in one line within "
            f"{lim['wall_s']:g} s and {lim['above_start_mb']:.0f} MB above a bare interpreter "
            f"(median {s['wall_s_median']} s, slowest {s['wall_s_max']} s, most "
            f"{s['above_start_mb_max']} MB; a remote storage's probe within 5 s)"
            + (f"; not within them: {', '.join(f'`{m}`' for m in missed)}" if missed else "")
            + f" ({when}, `python scripts/bench_refusals.py --json {rel}`, "
            f"{plural(d['cpus'], 'core')}{load}).")


# the generalist's development variants: (run name under results/runs/generalist_dev, what it is)
GENERALIST_VARIANTS = (
    ("gen_a", "attention, width 64, 2 blocks, 10 PPO epochs, pooling mean+max, n 3-8, m 3-10"),
    ("gen_b", "encoder: width 32, 1 block"),
    ("gen_e", "epochs: width 32, 1 block, 4 PPO epochs"),
    ("gen_c", "pooling: width 32, 1 block, the critic pools the mean alone"),
    ("gen_d", "distribution: width 32, 1 block, n 4-6, m 5-7, perimeter mounts"),
)


# the MAPPO generalists' development runs: (run name under results/runs/generalist_dev, its
# method, what it is)
MAPPO_GENERALIST_VARIANTS = (
    ("mappo_fast", "mappo", "MAPPO: width 32, 1 block, 2 PPO epochs, 4 minibatches, 16 copies, "
                            "critic without attention, n 3-8, m 3-10"),
    ("mappo_bc_fast", "mappo_bc", "MAPPO + imitation: the same, after cloning the scripted "
                                  "rule on 70,000 demonstration steps"),
)


def generalist_dev_table() -> str:
    """The generalist's development variants (results/generalist/dev_<run>.json, written by
    scripts/generalist_dev.py) beside the shipped specialist and the rules, on the presets and
    the development layouts; each variant's training time from its run's summary.json."""
    return _generalist_table([(name, "hrl", what) for name, what in GENERALIST_VARIANTS],
                             "training seed 0, the shipped executors of seed 0, 60,416 decisions "
                             "(302,080 control steps) each")


def mappo_generalist_dev_table() -> str:
    """The MAPPO generalist's development runs (``scripts/generalist_dev.py --method mappo``)
    beside the shipped MAPPO specialist and the rules, as `generalist_dev_table`."""
    return _generalist_table(MAPPO_GENERALIST_VARIANTS,
                             "training seed 0, 329,600 control steps (a tenth of the "
                             "generalist's budget, demonstrations included)")


def _generalist_table(variants, what: str) -> str:
    """The rows of ``variants`` ((run, method, what)) that have results, then each method's
    specialist and the rules of the first one's file."""
    rows, first, specialists = [], None, {}
    for name, method, label in variants:
        rel = f"results/generalist/dev_{name}.json"
        if not (common.ROOT / rel).is_file():
            continue
        d = _read(rel)
        res = _get(d, ("results",), rel)
        layouts = [k.split("/", 1)[1] for k in res if k.startswith(f"{method}/")]
        first = first or (d, layouts, rel)
        specialists.setdefault(method, res)
        s = _read(f"results/runs/generalist_dev/{name}/summary.json")
        rows.append([f"`{name}` {label}"] + [f"{res[f'{method}/{x}']['vdm2c']['mean']:.2f}"
                                             for x in layouts]
                    + [f"{s['wall_s']:,.0f}", f"{100 * s['best_score']:.1f}"])
    if first is None:
        raise TableError("no results/generalist/dev_*.json of these runs: run "
                         "scripts/generalist_dev.py")
    d, layouts, rel = first
    others = [(f"specialist ({method})", "specialist", res) for method, res in specialists.items()]
    others += [(rule, rule, d["results"]) for rule in ("scripted", "greedy")]
    for label, key, res in others:
        if any(f"{key}/{x}" in res for x in layouts):
            rows.append([f"*{label}*"] + [f"{res[f'{key}/{x}']['vdm2c']['mean']:.2f}"
                                          if f"{key}/{x}" in res else "-" for x in layouts]
                        + ["", ""])
    return (f"VDM2C (%), mean over {plural(d['episodes'], 'episode')} of the development split "
            f"per layout (the same episodes for every row); {what}; training seconds on one "
            "core shared with a sweep; best validation VDM2C (%) on the training "
            "distribution.\n\n"
            + _table(["run"] + layouts + ["training s", "best validation"], rows))
