"""The search's choice: each method's best trial by VDM2C on the selection seeds (protocol 1:
validation seeds; `amot_mj.sweep.protocol`) (`choose`), and reading it back (`read_choice`)."""

from __future__ import annotations

import json
from pathlib import Path

from amot_mj.errors import ConfigError
from amot_mj.io import atomic_write_json, read_json
from amot_mj.sweep.jobs import executor_jobs, search_jobs
from amot_mj.sweep.load import draw_trials
from amot_mj.sweep.schema import SweepSpec
from amot_mj.text import plural


def read_choice(spec: SweepSpec, results_dir: str | Path) -> dict | None:
    """The search's choice from ``<results>/search/choice.json``.

    Args:
        spec: The sweep; its name and drawn trials must be those the choice was made for.
        results_dir: The sweep's results folder (``results/<sweep>``).

    Returns:
        The choice as `choose` returned it, or None where the sweep has no search or the
        choice is not made yet.

    Raises:
        ConfigError: The file was made for another sweep or other trials.
    """
    f = Path(results_dir) / "search" / "choice.json"
    if spec.search is None or not f.is_file():
        return None
    d = read_json(f, "search choice", ("sweep", "choice"),
                  "delete it; the next sweep run scores the trials again")
    if d["sweep"] != spec.name or d.get("trials") != draw_trials(spec.search):
        raise ConfigError(f"{f} was made for other search trials (sweep {d['sweep']!r}); delete "
                          "it and the search runs, or restore the sweep file it was made with")
    return d["choice"]


def choose(spec: SweepSpec, runs_dir, results_dir: str | Path, log=print) -> dict:
    """Score every trial on the selection seeds (protocol 1: validation; cached per trial; the
    missing ones as Ray tasks, one CPU each), pick each method's best, and write
    ``<results>/search/scores.json`` and ``choice.json``.

    Args:
        spec: The sweep, with a ``search`` section; its trials have trained.
        runs_dir: Where the run folders live: a local folder or a `amot_mj.cluster.Runs`.
        results_dir: The sweep's results folder; each trial's score is cached as
            ``search/<method>_<preset>_t<trial>.json`` there.
        log: Called with each line of progress.

    Returns:
        {``"<method>/<preset>"`` (``"<method>/*"`` with one search preset): {``"trial"``: the
        best trial's index, ``"args"``: its arguments, ``"val_vdm2c"``: its mean score}};
        ties go to the earlier trial.
    """
    from amot_mj.cluster import Runs, evaluate_all
    from amot_mj.sweep.protocol import default_episodes, selection_split

    runs = Runs.coerce(runs_dir)
    s, out = spec.search, Path(results_dir) / "search"
    n = int(s.get("val_episodes", default_episodes(spec.protocol)))
    split = selection_split(spec.protocol)
    presets = s.get("presets", spec.presets)
    scores, choice = {}, {}
    trials = draw_trials(s)
    jobs = search_jobs(spec, runs.plan_root())
    by_key = {j.key: j for j in executor_jobs(spec, runs.plan_root()) + jobs}
    cells, todo = [], []
    for job in jobs:
        if "/executors/" in job.key:
            continue
        name = job.run_dir.name
        method, preset, _ = name.rsplit("_", 2)  # <method>_<preset>_t<trial>
        f = out / f"{name}.json"
        cells.append((method, preset, f))
        old = read_json(f, "trial score", ("episodes",)) if f.is_file() else None
        if not (old and old["episodes"] == n and old.get("split", "validation") == split):
            ex = by_key[job.deps[0]].run_dir.parent if job.deps else None
            todo.append((f, {"method": method, "preset": preset, "episodes": n,
                             "split": split, "episode_steps": None,
                             "run": str(job.run_dir) if runs.direct else runs.rel(job.run_dir),
                             "executors": None if ex is None else runs.rel(ex)}))
    for f, _ in todo:
        log(f"  scoring {f.stem} on {plural(n, split + ' episode')}")
    evaluate_all([i for _, i in todo], runs, log, "trial scores",  # each written as it arrives
                 on_result=lambda i, r: atomic_write_json(todo[i][0], r))
    for method, preset, f in cells:
        r = read_json(f, "trial score", ("vdm2c",))
        scores.setdefault(f"{method}/{preset}", []).append(r["vdm2c"]["mean"])
    for key, vals in scores.items():
        method, preset = key.split("/")
        best = max(range(len(vals)), key=lambda i: (vals[i], -i))
        pick = {"trial": best, "args": trials[method][best], "val_vdm2c": vals[best]}
        choice[key if len(presets) > 1 else f"{method}/*"] = pick
    atomic_write_json(out / "scores.json", {"sweep": spec.name, "val_episodes": n,
                                            "split": split, "scores": scores})
    atomic_write_json(out / "choice.json", {"sweep": spec.name, "trials": trials,
                                            "choice": choice})
    log(f"  search choice: {json.dumps(choice)}")
    return choice
