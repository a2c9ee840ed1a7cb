"""Where a sweep's wall time went: trainings, evaluation, tables and figures, and how busy the
cores were (recorded task time divided by wall time x cores)."""

from __future__ import annotations

import os
from pathlib import Path

from amot_mj.io import atomic_write_json, read_json
from amot_mj.text import plural

__all__ = ["PHASES", "phase_of", "phases_record", "timing_record", "write_timing"]


def _recorded_evaluation_s(results_dir: Path, since: float) -> tuple[float, int]:
    """The evaluation tasks' own wall seconds (each evaluation JSON's ``wall_s``) of the files
    written at or after ``since`` (a ``time.time()``), and their number."""
    total, n = 0.0, 0
    for split in ("test", "test2", "test3", "eval", "val", "sel"):
        for f in sorted((results_dir / split).glob("*.json")):
            if f.stat().st_mtime < since:
                continue  # an earlier invocation's (a cached evaluation is not recomputed)
            try:
                wall = read_json(f, "evaluation file").get("wall_s")
            except ValueError:
                continue
            if isinstance(wall, (int, float)):
                total, n = total + float(wall), n + 1
    return total, n


PHASES = ("search", "confirmation", "main")


def phase_of(key: str) -> str:
    """The phase a sweep's training of this key belongs to: ``"confirmation"``
    (``search/confirm/...``), ``"search"`` (``search/...``: the trials and their own executors)
    or ``"main"``."""
    return "confirmation" if key.startswith("search/confirm/") else "search" if \
        key.startswith("search/") else "main"


def _scoring_s(folder: Path, since: float | None) -> float:
    """The wall seconds recorded in the trial scores of ``folder`` (``<results>/search`` or
    ``search/confirm``): those written at or after ``since`` (None: every one)."""
    total = 0.0
    for f in sorted(folder.glob("*.json")):
        if f.name in ("choice.json", "ranking.json", "scores.json") or (
                since is not None and f.stat().st_mtime < since):
            continue
        try:
            wall = read_json(f, "trial score").get("wall_s")
        except ValueError:
            continue
        if isinstance(wall, (int, float)):
            total += float(wall)
    return total


def phases_record(results_dir, runs: list, done_before: frozenset, since: float,
                  phases: dict | None) -> dict:
    """Each phase's time: {``"search"`` | ``"confirmation"`` | ``"main"``: {``"wall_s"`` (this
    invocation's, from ``phases``; None where it ran nothing), ``"trainings"`` and
    ``"recorded_training_s"`` (this invocation's, as the whole record counts them),
    ``"sweep_trainings"`` and ``"sweep_recorded_training_s"`` (every run on record, earlier
    invocations' too), and for the search and the confirmation ``"recorded_scoring_s"`` and
    ``"sweep_recorded_scoring_s"`` (their trial scores' own evaluation time)}}."""
    out = {}
    res = Path(results_dir)
    for name in PHASES:
        mine = [r for r in runs if phase_of(r["key"]) == name]
        now = [r for r in mine if r.get("key") not in done_before]
        rec = {"wall_s": None if not phases or phases.get(name) is None else float(phases[name]),
               "trainings": len(now),
               "recorded_training_s": sum(float(r["wall_s"]) for r in now),
               "sweep_trainings": len(mine),
               "sweep_recorded_training_s": sum(float(r["wall_s"]) for r in mine)}
        if name != "main":
            folder = res / "search" / ("confirm" if name == "confirmation" else "")
            rec["recorded_scoring_s"] = _scoring_s(folder, since)
            rec["sweep_recorded_scoring_s"] = _scoring_s(folder, None)
        out[name] = rec
    return out


def timing_record(results_dir, wall: dict, cores: int, since: float,
                  trained: bool = True, done_before: frozenset = frozenset(),
                  phases: dict | None = None) -> dict:
    """The sweep's timing: ``wall`` = {"trainings": s, "evaluation": s, "tables": s} as the driver
    measured them; recorded training time from ``manifest.json`` (every run's ``wall_s``: for a
    sweep from a clean storage, what this invocation trained), recorded evaluation time from the
    evaluation files written since ``since``; utilisation = recorded / (wall x cores) for the
    trainings, the evaluation and both together. ``trained`` False (``--no-train``): the
    recorded training time is the sweep's, not this invocation's, and takes no share. Each
    phase's time (`phases_record`, ``phases`` its wall seconds as `run_sweep` measured them)
    is under ``"phases"``."""
    res = Path(results_dir)
    manifest = read_json(res / "manifest.json", "sweep manifest") if (
        res / "manifest.json").is_file() else {"runs": []}
    timed = [r for r in manifest.get("runs", []) if isinstance(r.get("wall_s"), (int, float))]
    runs = [r for r in timed if r.get("key") not in done_before]
    train_s = sum(float(r["wall_s"]) for r in runs)
    eval_s, n_eval = _recorded_evaluation_s(res, since)

    def share(task_s, wall_s):
        return None if not wall_s else task_s / (wall_s * cores)

    w_train, w_eval = float(wall.get("trainings", 0.0)), float(wall.get("evaluation", 0.0))
    mine = train_s if trained else 0.0
    return {"cores": cores, "wall_s": {k: float(v) for k, v in wall.items()}, "trained": trained,
            "finished_before": len(done_before),
            "wall_total_s": float(sum(wall.values())),
            "recorded_training_s": train_s, "trainings": len(runs),
            "recorded_evaluation_s": eval_s, "evaluations": n_eval,
            "utilisation": {"trainings": share(mine, w_train) if trained else None,
                            "evaluation": share(eval_s, w_eval),
                            "trainings_and_evaluation": share(mine + eval_s,
                                                              (w_train if trained else 0.0)
                                                              + w_eval)},
            "phases": phases_record(res, timed, done_before, since, phases)}


def write_timing(results_dir, wall: dict, cores: int | None, since: float,
                 trained: bool = True, done_before: frozenset = frozenset(),
                 phases: dict | None = None) -> tuple[Path, str]:
    """`timing_record` into ``<results>/timing.json``; returns the path and a one-line summary."""
    cores = cores or os.cpu_count() or 1
    rec = timing_record(results_dir, wall, cores, since, trained, done_before, phases)
    u = rec["utilisation"]

    def pct(v):
        return "-" if v is None else f"{100 * v:.0f}%"

    line = (f"wall {rec['wall_total_s']:.0f} s (trainings {rec['wall_s'].get('trainings', 0):.0f}"
            f", evaluation {rec['wall_s'].get('evaluation', 0):.0f}, tables "
            f"{rec['wall_s'].get('tables', 0):.0f}); recorded training "
            f"{rec['recorded_training_s'] / 3600:.2f} core-h over {plural(rec['trainings'], 'run')}, "
            f"evaluation {rec['recorded_evaluation_s'] / 3600:.2f} core-h over "
            f"{plural(rec['evaluations'], 'file')}; utilisation of {plural(cores, 'core')}: "
            "trainings "
            f"{pct(u['trainings'])}, evaluation {pct(u['evaluation'])}, both "
            f"{pct(u['trainings_and_evaluation'])}; the sweep's recorded training by phase: "
            + ", ".join(f"{k} {v['sweep_recorded_training_s'] / 3600:.2f} core-h"
                        for k, v in rec["phases"].items() if v["sweep_trainings"]))
    return atomic_write_json(Path(results_dir) / "timing.json", rec), line
