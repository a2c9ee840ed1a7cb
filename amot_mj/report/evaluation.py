"""The report's inputs: every run evaluated on a split's seeds (`evaluate_runs`, cached as
JSON), the runs' progress files (`copy_progress`) and the seeds to ship (`best_seeds`); the
frozen protocol is `amot_mj.report.freeze`."""

from __future__ import annotations

import shutil
from pathlib import Path

from amot_mj.io import atomic_write_json, read_json
from amot_mj.policies.diagnostic import DIAGNOSTICS
from amot_mj.report.names import _keys, eval_file, run_folder
from amot_mj.sweep.portable import portable_paths
from amot_mj.sweep.schema import SweepSpec
from amot_mj.text import plural


def _item(runs, spec: SweepSpec, method: str, preset: str, seed, n: int, split: str,
          episode_steps) -> dict:
    """What an evaluation task needs: the method, its settings, and where its run folder
    (and a coordinator's executors) live."""
    item = {"method": "hrl" if method == "hrl_bc" else method, "preset": preset, "episodes": n,
            "split": split, "episode_steps": episode_steps, "run": None, "executors": None}
    if seed is None:
        return item
    if runs.direct:
        item["run"] = str(run_folder(runs.local / spec.name, method, preset, seed))
        return item
    rel = run_folder(Path(spec.name), method, preset, seed)
    item["run"] = rel.as_posix()
    if method in ("hrl", "hrl_bc"):
        item["executors"] = (rel.parent / "executors").as_posix()
    return item


def run_fingerprint(runs, spec: SweepSpec, method: str, preset: str, seed,
                    sweep: str | None = None) -> str | None:
    """The sha256 over every ``summary.json`` in the run folders an evaluation loads (a
    hierarchy's: its coordinator's and its seed's executors'; an executors folder: each
    executor's), None for an untrained method or a missing run. A
    retrained run has another one (its recorded wall time, at least), so an evaluation on file
    is reused only for the training it evaluated. ``sweep`` names the sweep whose run folders
    hold it (default: ``spec``'s own)."""
    import hashlib

    if seed is None:
        return None
    root = Path(sweep or spec.name)
    rel = run_folder(root, method, preset, seed).as_posix()
    folders = [rel]
    if method in ("hrl", "hrl_bc"):  # a coordinator acts through its seed's executors
        folders.append(run_folder(root, "hrl-oracle-assign", preset, seed).as_posix())
    store = runs.store()
    h, found = hashlib.sha256(), False
    for folder in folders:
        for name in store.files(folder):
            if name.rsplit("/", 1)[-1] == "summary.json":
                found = True
                h.update(name.encode() + b"\0" + store.read_bytes(name) + b"\0")
    return h.hexdigest() if found else None


def on_file(f: Path, episodes: int, fingerprint: str | None) -> bool:
    """Whether the evaluation JSON ``f`` can be reused: it holds ``episodes`` episodes of the run
    whose `run_fingerprint` is ``fingerprint`` (a file from another training is evaluated
    again)."""
    if not f.is_file():
        return False
    rec = read_json(f, "evaluation", ("episodes",),
                    "delete it; the next report evaluates that run again")
    return rec["episodes"] == episodes and rec.get("run_fingerprint") == fingerprint


def evaluate_runs(spec: SweepSpec, runs_dir, results_dir, episodes: int, val_episodes: int = 10,
                  progress: bool = False, log=print, episode_steps: int | None = None,
                  split: str = "evaluation", also: tuple[str, ...] = (), guard=None) -> dict:
    """Evaluation JSON per (method, preset, seed) on ``split``, and the trained runs' scores on
    the selection seeds (protocol 1: validation; `amot_mj.sweep.protocol`).

    Every evaluation not yet on file (or on file for another training of its run) runs as a
    Ray task of one CPU (`amot_mj.cluster`), each written as it arrives. The untrained rows
    (Greedy, the scripted pair rule, the Oracle) are evaluated once per preset; with the
    hierarchy, the diagnostic rows are added on the development split only.

    Args:
        spec: The sweep.
        runs_dir: Where the run folders live: a local folder or a `amot_mj.cluster.Runs` (a
            storage URI).
        results_dir: The sweep's results folder; the evaluations go under its split folders
            (`amot_mj.report.SPLIT_DIRS`: ``test/``, ``test2/``, ``eval/``, ``val/``, ``sel/``).
        episodes: Episodes per evaluation on ``split`` (and on the splits ``also``).
        val_episodes: Episodes per evaluation on the selection split.
        progress: Not read: the evaluations run as Ray tasks, which ``log`` reports.
        log: Called with each line of progress.
        episode_steps: Control steps per episode; None: each preset's configured length.
        split: ``"test"``, ``"test2"`` or ``"evaluation"``.
        also: Further splits whose missing evaluations run in the same batch (their results
            are written, not returned).
        guard: Called with no arguments before any test-split evaluation runs (the report's
            check of the frozen protocol, `amot_mj.report.freeze`); None refuses a test split
            with evaluations to run.

    Returns:
        {(method, preset, training seed or None for an untrained row): the evaluation result
        on ``split``, as its JSON holds it}.

    Raises:
        ProtocolError: Test-split evaluations are to run and no ``guard`` is given (or the
            ``guard`` raises it).
    """
    from amot_mj.cluster import Runs, evaluate_all
    from amot_mj.errors import ProtocolError
    from amot_mj.seeds import TEST_SPLITS
    from amot_mj.sweep.protocol import selection_split

    runs = Runs.coerce(runs_dir)
    res = Path(results_dir)
    sel = selection_split(spec.protocol)
    diagnostics = DIAGNOSTICS if "hrl" in spec.methods else ()
    cells = [k for p in spec.presets
             for m in (*spec.methods, "greedy", "scripted", "oracle", *diagnostics)
             for k in _keys(m, p, spec.seeds)]
    wanted, todo, prints = [], [], {}
    for main in (split, *[a for a in also if a != split]):
        for method, preset, seed in cells:
            if (method, preset, seed) not in prints:
                prints[method, preset, seed] = run_fingerprint(runs, spec, method, preset, seed)
            fp = prints[method, preset, seed]
            for sp, n in ((main, episodes), (sel, val_episodes)):
                if sp == sel and (seed is None or method in DIAGNOSTICS):
                    continue  # selection scores choose what to ship: trained methods only
                if sp in TEST_SPLITS and method in DIAGNOSTICS:
                    continue  # the diagnostics explain the development evaluation
                f = eval_file(res, sp, method, preset, seed)
                if main == split:
                    wanted.append(((method, preset, seed), sp, f))
                if any(t[0] == f for t in todo):
                    continue
                if not on_file(f, n, fp):
                    log(f"  evaluating {f.stem} on {plural(n, f'{sp} episode')}")
                    todo.append((f, _item(runs, spec, method, preset, seed, n, sp,
                                          episode_steps), fp))
    if any(i["split"] in TEST_SPLITS for _, i, _ in todo):
        if guard is None:
            raise ProtocolError("a test split is evaluated only after the protocol is frozen: "
                                "run the report (amot-mj sweep --split test), which checks it")
        guard()
    evaluate_all([i for _, i, _ in todo], runs, log,  # each written as it arrives
                 on_result=lambda i, r: atomic_write_json(
                     todo[i][0], {**r, "run_fingerprint": todo[i][2]}))
    out = {}
    for key, sp, f in wanted:
        if sp == split:
            out[key] = read_json(f, "evaluation", ("per_episode",))
    return out


def copy_progress(spec: SweepSpec, runs_dir, results_dir) -> int:
    """Each run's progress.csv, summary.json, config.json, init.json, bc.json (its cloning record
    and before-RL report, `amot_mj.train.cloning`) and validation.csv (search
    trials too) under ``<results>/progress/``, so the tables' and figure's inputs are kept in git
    and the figure is redrawn without runs/ (from a storage URI: downloaded).

    Args:
        spec: The sweep; its ``<runs>/<name>/seed*/`` and ``search/`` folders are copied.
        runs_dir: Where the run folders live: a local folder or a `amot_mj.cluster.Runs`.
        results_dir: The sweep's results folder.

    Returns:
        The number of files copied; each ``config.json`` is written with its run-folder paths
        as ``<runs>/...`` (`portable_config`).
    """
    import fnmatch

    from amot_mj.cluster import Runs

    runs = Runs.coerce(runs_dir)
    patterns = ("progress.csv", "summary.json", "config.json", "init.json", "bc.json",
                "validation.csv")
    n = 0
    if runs.direct:
        runs_root = runs.local / spec.name
        for pattern in patterns:
            for top in ("seed*", "search"):
                for src in runs_root.glob(f"{top}/**/{pattern}"):
                    dst = Path(results_dir) / "progress" / src.relative_to(runs_root)
                    dst.parent.mkdir(parents=True, exist_ok=True)
                    if pattern == "config.json":
                        dst.write_bytes(portable_config(src.read_bytes(), spec.name))
                    else:
                        shutil.copyfile(src, dst)
                    n += 1
        return n
    from amot_mj.io import atomic_write_bytes

    store = runs.store()
    for f in store.files(spec.name):
        parts = f.split("/")[1:]
        if len(parts) >= 2 and parts[-1] in patterns and (
                fnmatch.fnmatch(parts[0], "seed*") or parts[0] == "search"):
            data = store.read_bytes(f)
            atomic_write_bytes(Path(results_dir) / "progress" / "/".join(parts),
                               portable_config(data, spec.name)
                               if parts[-1] == "config.json" else data)
            n += 1
    return n


def portable_config(data: bytes, sweep: str) -> bytes:
    """A run's ``config.json`` (or any JSON file of the sweep) with every absolute path into
    the sweep's run folders (its ``run_dir``, a coordinator's ``executors``) written as
    ``<runs>/<sweep>/...`` (`portable_paths`): the results hold no machine's paths.

    Args:
        data: The file's bytes.
        sweep: The sweep's name.

    Returns:
        The rewritten bytes; ``data`` itself where nothing changes or it is not JSON.
    """
    import json

    from amot_mj.io import parse_json

    try:
        old = parse_json(data, "evaluation file")
    except ValueError:
        return data  # not JSON: copied as it is (the report reads only its own fields)
    new = portable_paths(old, sweep)
    return data if new == old else (json.dumps(new, indent=2) + "\n").encode()


def best_seeds(spec: SweepSpec, results_dir) -> dict:
    """The training seed to ship of each trained (method, preset): its best VDM2C on the
    selection seeds (protocol 1: validation seeds), never on evaluation or test.

    Args:
        spec: The sweep.
        results_dir: The sweep's results folder, whose selection-split evaluations
            (`evaluate_runs`) are read.

    Returns:
        {(method, preset): training seed}; ties go to the lower seed.

    Raises:
        FileFormatError: A selection-split evaluation is missing or malformed.
    """
    from amot_mj.sweep.protocol import selection_split

    res = Path(results_dir)
    sel = selection_split(spec.protocol)
    out = {}
    for p in spec.presets:
        for m in spec.methods:
            scores = {s: read_json(eval_file(res, sel, m, p, s), sel,
                                   ("vdm2c",))["vdm2c"]["mean"] for s in spec.seeds}
            out[(m, p)] = max(scores, key=lambda s: (scores[s], -s))
    return out
