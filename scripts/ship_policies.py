#!/usr/bin/env python
"""Copy trained policies from runs/ into assets/policies/ (what make_policy loads by default).

Without --sweep (the layout of single runs)::

    assets/policies/executors/k{k}.pt|json          <- runs/executors/k{k}/best/policy.*
    assets/policies/hrl/<preset>/coordinator.pt|json, config.json
                                                    <- runs/coordinator_<preset>/best/policy.*
    assets/policies/<algo>/<preset>/policy.pt|json  <- runs/<algo>_<preset>/best/policy.* (else final)

With --sweep SWEEP.yaml: for every (method, preset), the training seed that
``<results>/shipped_seeds.json`` names (the best on validation seeds, never on evaluation
seeds; `amot_mj.report.best_seeds`)::

    assets/policies/hrl/<preset>/...     <- <runs>/<sweep>/seed<s>/coordinator_<preset>/best
    assets/policies/hrl_bc/<preset>/...  <- <runs>/<sweep>/seed<s>/coordinator_bc_<preset>/best
    assets/policies/executors_<sweep>/seed<s>/k{k}.*  <- <runs>/<sweep>/seed<s>/executors/k{k}/best
                                         (the seeds no shipped coordinator uses any more are
                                         removed from executors_<sweep>/)
    assets/policies/<method>/<preset>/...  <- <runs>/<sweep>/seed<s>/<method>_<preset>/best
                                            (mappo, mappo_bc, maddpg: the best validation
                                            checkpoint, as for every learned method)
    assets/policies/SHIPPED.json         which sweep and seed each shipped file came from
                                         ({"sweeps": {name: record}}, one record per sweep)

With --generalist RUN --name NAME: a layout-free (entity) coordinator run and its executors,
which must already be shipped under the destination (the generalist's config.json names them
by a path relative to its folder), or a MAPPO generalist run (``train-marl`` over a layout
distribution; with ``--bc-steps``, MAPPO + imitation)::

    assets/policies/hrl_generalist/<name>/coordinator.pt|json, config.json  <- RUN/best/policy.*
    assets/policies/mappo_generalist/<name>/policy.pt|json, config.json     <- RUN/best/policy.*
    assets/policies/mappo_bc_generalist/<name>/...                          (the same)
    assets/policies/SHIPPED.json         {"generalists": {"<folder>/<name>": {"run": RUN}}}
                                         beside "sweeps"

With --sweep of a generalists' sweep (a ``table`` section, sweeps/generalists.yaml): each
generalist's seed that its report chose (``<results>/table.json``'s ``shipped_seeds``)::

    assets/policies/hrl_generalist/<sweep>/...       <- <runs>/<sweep>/seed<s>/coordinator_train-layouts
    assets/policies/executors_<sweep>/seed<s>/k{k}.* <- <runs>/<sweep>/seed<s>/executors/k{k}/best
    assets/policies/mappo_generalist/<sweep>/...     <- <runs>/<sweep>/seed<s>/mappo_train-layouts
    assets/policies/mappo_bc_generalist/<sweep>/...  <- <runs>/<sweep>/seed<s>/mappo_bc_train-layouts
    assets/policies/SHIPPED.json         "generalists" entries with their sweep, seed and file: a
                                         loader takes a sweep's generalist before a development one
"""

from __future__ import annotations

import shutil
import sys
from dataclasses import dataclass
from pathlib import Path

from amot_mj.cli import arg, parse, run_main
from amot_mj.config import TABLE1_PRESETS
from amot_mj.errors import UsageError
from amot_mj.io import atomic_write, atomic_write_json, read_json
from amot_mj.sweep.schema import SweepSpec


@dataclass
class Args:
    """Copy the best/final policies of finished runs into assets/policies/."""

    runs_dir: str = arg("runs", "where the run folders are")
    dest: str = arg("assets/policies", "destination folder")
    sweep: str | None = arg(None, "ship the best-validation seeds of this sweep file")
    results: str | None = arg(None, "the sweep's results folder (default: results/<sweep name>)")
    storage: str | None = arg(None, "with --sweep: read the run folders from this storage (a "
                              "folder or a URI pyarrow or fsspec opens, as the sweep's "
                              "--storage) instead of --runs-dir")
    generalist: str | None = arg(None, "ship this generalist run folder: a coordinator's "
                                 "(amot-mj train-coordinator --policy entity) as "
                                 "hrl_generalist/<--name>, a MAPPO generalist's as "
                                 "mappo_generalist/<--name> (mappo_bc_generalist with "
                                 "imitation)")
    name: str = arg("default", "with --generalist: the shipped generalist's folder name")


def copy_pair(src_stem: Path, dst_stem: Path) -> None:
    dst_stem.parent.mkdir(parents=True, exist_ok=True)
    for ext in (".pt", ".json"):
        atomic_write(dst_stem.with_suffix(ext),
                     lambda tmp, ext=ext: shutil.copyfile(src_stem.with_suffix(ext), tmp))


def ship_coordinator(run: Path, out: Path, executors_rel: str) -> None:
    copy_pair(run / "best" / "policy", out / "coordinator")
    meta = read_json(run / "config.json", "run config", ("config",))
    meta["executors"] = executors_rel  # relative to the shipped folder
    atomic_write_json(out / "config.json", meta)


def ship_generalist(a) -> str:
    """Ship the generalist run ``a.generalist`` as ``<dest>/hrl_generalist/<a.name>/``; its
    executors must lie under ``dest`` already (shipped), so that the folder stands alone."""
    import os
    import re

    from amot_mj.policies.generalist import SHIPPED_FOLDER, is_generalist

    run, dest = Path(a.generalist), Path(a.dest)
    if not re.fullmatch(r"[A-Za-z0-9][A-Za-z0-9_.-]{0,63}", a.name):
        raise UsageError(f"--name {a.name!r:.80}: give a plain folder name (letters, digits, "
                         "'_', '.', '-')")
    mappo = _mappo_generalist(run)
    if mappo is not None:
        out = dest / mappo / a.name
        copy_pair(run / "best" / "policy", out / "policy")
        atomic_write_json(out / "config.json", read_json(run / "config.json", "run config",
                                                         ("config",)))
        _record_generalist(dest, f"{mappo}/{a.name}", run)
        return f"{mappo} {a.name} (from {run})"
    if not (run / "best" / "policy.pt").is_file() or not is_generalist(run):
        raise UsageError(f"--generalist {run}: no trained generalist coordinator there "
                         "(best/policy.pt of an entity policy); train one with amot-mj "
                         "train-coordinator --policy entity")
    meta = read_json(run / "config.json", "run config", ("config", "executors"))
    executors = (run / meta["executors"]).resolve()
    if not executors.is_relative_to(dest.resolve()):
        raise UsageError(f"--generalist {run}: its executors {executors} are not under --dest "
                         f"{dest}; train it over shipped executors (assets/policies/"
                         "executors_table1/seed0) so that the shipped folder stands alone")
    out = dest / SHIPPED_FOLDER / a.name
    ship_coordinator(run, out, Path(os.path.relpath(executors, out.resolve())).as_posix())
    _record_generalist(dest, f"{SHIPPED_FOLDER}/{a.name}", run)
    return f"{SHIPPED_FOLDER} {a.name} (from {run})"


def _mappo_generalist(run: Path) -> str | None:
    """The shipped folder a MAPPO generalist run goes to (``mappo_generalist``, or
    ``mappo_bc_generalist`` where it cloned first); None where ``run`` is no such run."""
    from amot_mj.policies.marl import GENERALIST_FOLDERS

    try:
        meta = read_json(run / "best" / "policy.json", "policy description")
        hp = read_json(run / "config.json", "run config", ("hp",))["hp"]
    except (ValueError, OSError):
        return None
    if meta.get("algo") != "mappo" or (meta.get("policy") or {}).get("class") != "entity":
        return None
    return GENERALIST_FOLDERS["mappo_bc" if hp.get("bc_steps") else "mappo"]


def _record_generalist(dest: Path, key: str, run: Path, **extra) -> None:
    """SHIPPED.json's ``generalists`` entry ``<folder>/<name>`` for ``run`` (and ``extra``: a
    sweep's name, seed and file)."""
    record = read_json(dest / "SHIPPED.json", "shipped-policies record") \
        if (dest / "SHIPPED.json").is_file() else {}
    gens = record.setdefault("generalists", {})
    for old in [k for k in gens if "/" not in k]:  # a coordinator's, recorded by name alone
        gens[f"hrl_generalist/{old}"] = gens.pop(old)
    gens[key] = {"run": run.as_posix(), **extra}
    atomic_write_json(dest / "SHIPPED.json", record)


def ship_sweep(a) -> list[str]:
    from amot_mj.sweep import load_sweep

    spec = load_sweep(a.sweep)
    results = Path(a.results or f"results/{spec.name}")
    if spec.table is not None:  # generalists: each method's chosen seed, named by the sweep
        if a.storage:
            raise UsageError(f"{a.sweep} trains generalists: ship them from a local copy of its "
                             "run folders (--runs-dir), not --storage")
        return ship_table_sweep(a, spec, results)
    chosen = read_json(results / "shipped_seeds.json", "shipped seeds", (),
                       "run the sweep's report first (scripts/sweep.py SWEEP --no-train)")
    runs, dest = Path(a.runs_dir) / spec.name, Path(a.dest)
    if a.storage:
        import tempfile

        with tempfile.TemporaryDirectory(prefix="amot-ship-") as scratch:
            return _ship(a, spec, chosen, fetch_chosen(a.storage, spec, chosen, Path(scratch)),
                         dest)
    return _ship(a, spec, chosen, runs, dest)


def ship_table_sweep(a, spec: SweepSpec, results: Path) -> list[str]:
    """A generalists' sweep (a ``table`` section): each generalist's training seed its report
    chose (``table.json``'s ``shipped_seeds``) as ``<dest>/<folder>/<sweep name>/``, the
    hierarchy's executors as ``<dest>/executors_<sweep name>/seed<s>/``; every file is checked
    before anything is copied, and SHIPPED.json records each one's sweep and seed (a loader
    prefers a sweep's generalist to a development one)."""
    from amot_mj.policies.generalist import SHIPPED_FOLDER
    from amot_mj.policies.marl import GENERALIST_FOLDERS
    from amot_mj.report import run_folder

    chosen = read_json(results / "table.json", "table over layouts", ("shipped_seeds",),
                       "run the sweep's report first (amot-mj sweep SWEEP --no-train)")[
                           "shipped_seeds"]
    runs, dest, preset = Path(a.runs_dir) / spec.name, Path(a.dest), spec.presets[0]
    plan, gens = [], []
    for row, seed in sorted(chosen.items()):
        method = row.removesuffix("_generalist")
        run = run_folder(runs, method, preset, seed)
        if method == "hrl":
            ex_dir = f"executors_{spec.name}/seed{seed}"
            plan += [("pair", runs / f"seed{seed}" / "executors" / f"k{k}" / "best" / "policy",
                      dest / ex_dir / f"k{k}") for k in spec.executors.k]
            plan.append(("coordinator", run, (dest / SHIPPED_FOLDER / spec.name,
                                              f"../../{ex_dir}")))
            gens.append((f"{SHIPPED_FOLDER}/{spec.name}", run, seed))
        else:
            out = dest / GENERALIST_FOLDERS[method] / spec.name
            plan.append(("pair", run / "best" / "policy", out / "policy"))
            gens.append((f"{GENERALIST_FOLDERS[method]}/{spec.name}", run, seed))
    missing = _missing(plan) + [r / "config.json" for _, r, _ in gens
                                if not (r / "config.json").is_file()]
    _refuse_missing(missing, f"--runs-dir {a.runs_dir}", runs.parent)
    _copy(plan)
    for kind, src, dst in plan:
        if kind == "pair" and dst.name == "policy":  # a MAPPO generalist records its run's config
            atomic_write_json(dst.parent / "config.json",
                              read_json(src.parent.parent / "config.json", "run config",
                                        ("config",)))
    for key, run, seed in gens:
        _record_generalist(dest, key, Path("<runs>") / spec.name / run.relative_to(runs),
                           sweep=spec.name, seed=seed, sweep_file=str(a.sweep))
    return [f"{key} (seed {seed})" for key, _, seed in gens]


def fetch_chosen(storage: str, spec: SweepSpec, chosen: dict, scratch: Path) -> Path:
    """Download what shipping the ``chosen`` seeds reads (each run's ``config.json``, ``best/``
    and ``final/``; a hierarchy's executors) from ``storage`` into ``scratch``; returns the
    sweep's folder there."""
    from amot_mj.report import run_folder
    from amot_mj.storage import RunStore

    store, name = RunStore(storage), spec.name
    for key, seed in sorted(chosen.items()):
        method, preset = key.split("/")
        rels = [run_folder(Path(name), method, preset, seed).as_posix()]
        if method in ("hrl", "hrl_bc"):
            rels += [f"{name}/seed{seed}/executors/k{k}" for k in spec.executors.k]
        for rel in rels:
            if not store.is_dir(rel):
                raise UsageError(f"--storage {store.uri} has no run folder {rel}; give the "
                                 "sweep's storage, or --runs-dir for local run folders")
            for sub in ("best", "final"):
                store.download(f"{rel}/{sub}", scratch / rel / sub)
            if store.is_file(f"{rel}/config.json"):
                (scratch / rel).mkdir(parents=True, exist_ok=True)
                (scratch / rel / "config.json").write_bytes(store.read_bytes(f"{rel}/config.json"))
    return scratch / name


def _plan(spec: SweepSpec, chosen: dict, runs: Path, dest: Path) -> list[tuple]:
    """What shipping ``chosen`` copies: (kind, source, destination) rows, kind "pair" (a
    policy's .pt and .json) or "coordinator" (a coordinator's pair and its config)."""
    from amot_mj.report import run_folder

    plan = []
    for key, seed in sorted(chosen.items()):
        method, preset = key.split("/")
        run = run_folder(runs, method, preset, seed)
        if method in ("hrl", "hrl_bc"):
            ex_dir = f"executors_{spec.name}/seed{seed}"
            plan += [("pair", runs / f"seed{seed}" / "executors" / f"k{k}" / "best" / "policy",
                      dest / ex_dir / f"k{k}") for k in spec.executors.k]
            plan.append(("coordinator", run, (dest / method / preset, f"../../{ex_dir}")))
        else:
            best = run / "best" / "policy"
            plan.append(("pair", best if best.with_suffix(".pt").is_file()
                         else run / "final" / "policy", dest / method / preset / "policy"))
    return plan


def _missing(plan: list[tuple]) -> list[Path]:
    """The files of ``plan`` that are not there; a coordinator's config.json is read too (a
    broken one raises here, before anything is copied)."""
    need = []
    for kind, src, _ in plan:
        stems = [src] if kind == "pair" else [src / "best" / "policy"]
        need += [st.with_suffix(e) for st in stems for e in (".pt", ".json")]
        if kind == "coordinator":
            need.append(src / "config.json")
            if need[-1].is_file():
                read_json(need[-1], "run config", ("config",))
    return [f for f in need if not f.is_file()]


def _refuse_missing(missing: list[Path], where: str, root: Path) -> None:
    """UsageError naming the first files of ``missing`` (relative to ``root``) where any is."""
    if missing:
        names = ", ".join(f.relative_to(root).as_posix() for f in missing[:3])
        more = f" and {len(missing) - 3} more" if len(missing) > 3 else ""
        raise UsageError(f"{where} lacks {len(missing)} file(s) the shipped seeds need: "
                         f"{names}{more}; finish those runs (the sweep command resumes them), "
                         "or give the folder or storage the sweep wrote; nothing was shipped")


def _copy(plan: list[tuple]) -> None:
    """Copy every row of ``plan`` (`_plan`'s form)."""
    for kind, src, dst in plan:
        if kind == "pair":
            copy_pair(src, dst)
        else:
            ship_coordinator(src, *dst)


def _ship(a, spec: SweepSpec, chosen: dict, runs: Path, dest: Path) -> list[str]:
    """Check that every file the chosen seeds need is there, then copy them: a run that is
    missing leaves ``dest`` as it was."""
    plan = _plan(spec, chosen, runs, dest)
    missing = _missing(plan)
    _refuse_missing(missing, f"--storage {a.storage}" if a.storage else f"--runs-dir {a.runs_dir}",
                    runs.parent)
    _copy(plan)
    keep = {f"seed{seed}" for key, seed in chosen.items() if key.split("/")[0] in ("hrl", "hrl_bc")}
    for old in sorted((dest / f"executors_{spec.name}").glob("seed*")):
        if old.name not in keep:  # executors this sweep shipped before, which no coordinator uses now
            shutil.rmtree(old)
    shipped = [f"{key.replace('/', ' ')} (seed {seed})" for key, seed in sorted(chosen.items())]
    record = {"sweep": spec.name, "sweep_file": str(a.sweep), "seeds": chosen}
    others = {}
    for name, rec in shipped_record(dest).items():  # what another sweep shipped and this replaced
        left = {k: v for k, v in rec.get("seeds", {}).items() if k not in chosen}
        if left and name != spec.name:
            others[name] = {**rec, "seeds": left}
    kept = {k: v for k, v in (read_json(dest / "SHIPPED.json", "shipped-policies record")
                              if (dest / "SHIPPED.json").is_file() else {}).items()
            if k not in ("sweeps", "sweep", "seeds", "sweep_file")}  # e.g. "generalists"
    atomic_write_json(dest / "SHIPPED.json", {**kept, "sweeps": {**others, spec.name: record}})
    return shipped


def shipped_record(dest: Path) -> dict:
    """{sweep name: record} already in ``dest/SHIPPED.json`` (each sweep ships its own presets;
    a record of the older one-sweep form is kept under its sweep's name)."""
    f = dest / "SHIPPED.json"
    if not f.is_file():
        return {}
    old = read_json(f, "shipped-policies record", (), "delete it; shipping again rewrites it")
    if "sweeps" in old and isinstance(old["sweeps"], dict):
        return dict(old["sweeps"])
    return {old["sweep"]: old} if isinstance(old.get("sweep"), str) else {}


def main(argv=None):
    a = parse(Args, argv)
    if a.storage is not None and not a.storage.strip():
        raise UsageError("--storage is empty; give the sweep's storage (a folder or a URI)")
    if a.storage and not a.sweep:
        raise UsageError("--storage ships a sweep's chosen seeds: give --sweep SWEEP.yaml too "
                         "(without a sweep, --runs-dir names the local run folders)")
    if a.generalist is not None:
        if a.sweep or a.storage:
            raise UsageError("--generalist ships one run folder; drop --sweep and --storage")
        print("shipped: " + ship_generalist(a))
        return
    if a.sweep:
        shipped = ship_sweep(a)
        print("shipped: " + ", ".join(shipped))
        return
    runs, dest = Path(a.runs_dir), Path(a.dest)
    if not runs.is_dir():
        raise UsageError(f"--runs-dir {runs} is not a folder; give the folder of the run folders")
    shipped = []
    for k in range(1, 9):
        src = runs / "executors" / f"k{k}" / "best" / "policy"
        if src.with_suffix(".pt").is_file():
            copy_pair(src, dest / "executors" / f"k{k}")
            shipped.append(f"executor k={k}")
    for p in TABLE1_PRESETS:
        coord = runs / f"coordinator_{p}"
        if (coord / "best" / "policy.pt").is_file():
            ship_coordinator(coord, dest / "hrl" / p, "../../executors")
            shipped.append(f"hrl {p}")
        for algo in ("mappo", "maddpg"):
            src = runs / f"{algo}_{p}" / "best" / "policy"
            if not src.with_suffix(".pt").is_file():
                src = runs / f"{algo}_{p}" / "final" / "policy"
            if src.with_suffix(".pt").is_file():
                copy_pair(src, dest / algo / p / "policy")
                shipped.append(f"{algo} {p}")
    print("shipped: " + (", ".join(shipped) or "nothing (no finished runs)"))


if __name__ == "__main__":
    sys.exit(run_main(main))
