"""Reading a sweep file: `load_sweep` (the whole file checked against the schema, and every
training's settings against its trainer's rules), and the search section's checks."""

from __future__ import annotations

import math
from pathlib import Path

import yaml

from amot_mj.errors import ConfigError
from amot_mj.io import parse_yaml
from amot_mj.sweep.schema import (  # noqa: F401  (draw_trials: read from here too)
    BASE,
    DISTRIBUTIONS,
    MAX_EPISODES,
    MAX_TRIALS,
    RESERVED,
    RUN_CONTROL,
    SEARCH_KEYS,
    TRAINER,
    SweepSpec,
    _int_in,
    _unique_list,
    check_trainer_args,
    describe,
    draw_trials,
    trainer_fields,
)


def load_sweep(path: str | Path) -> SweepSpec:
    """Read a sweep file and check it in full before anything runs.

    The checks: the schema (`SweepSpec`), the presets, the search, and every training's
    settings (their trainer's ``check()``).

    Args:
        path: The sweep file (``sweeps/*.yaml``; the format is in `amot_mj.sweep`).

    Returns:
        The typed `SweepSpec`.

    Raises:
        ConfigError: Naming what is wrong: a missing, unreadable or oversized file, bad YAML,
            or a bad field or training.
    """
    path = Path(path)
    if path.is_dir():
        raise ConfigError(f"sweep file {path} is a directory; give a sweep YAML file "
                          "(sweeps/*.yaml)")
    try:
        from amot_mj.config_files import MAX_YAML_BYTES

        if path.stat().st_size > MAX_YAML_BYTES:
            raise ConfigError(f"sweep file {path} has {path.stat().st_size} bytes, more than the "
                              f"{MAX_YAML_BYTES} allowed; is it a sweep file?")
        spec = parse_yaml(path.read_text())
    except FileNotFoundError:
        raise ConfigError(f"sweep file {path} does not exist") from None
    except (OSError, UnicodeDecodeError) as err:
        raise ConfigError(f"sweep file {path} cannot be read ({err})") from None
    except yaml.YAMLError as err:
        raise ConfigError(f"sweep file {path} is not valid YAML ("
                          f"{' '.join(str(err).split())[:300]})") from None
    except RecursionError:
        raise ConfigError(f"sweep file {path} is nested too deeply") from None
    typed = SweepSpec.check(spec, path)
    if "search" in spec:
        _check_search(spec, path)
    _check_set_pairs(spec, path)
    _check_trainings(typed)
    return typed


def _check_trainings(spec: SweepSpec) -> None:
    """Every training the sweep can run has settings its trainer accepts (their ``check()``, the
    command line's rules): the executors, the search's trials and the main trainings, these with
    each trial's arguments in turn as the search's choice. ConfigError naming the training."""
    from amot_mj.sweep.jobs import executor_jobs, plan, search_jobs

    here = Path(".")
    executor_jobs(spec, here)
    if spec.search is None:
        plan(spec, here)
        return
    search_jobs(spec, here)
    trials = draw_trials(spec.search)
    for t in range(min(len(v) for v in trials.values())):
        plan(spec, here, {f"{m}/*": {"trial": t, "args": v[t]} for m, v in trials.items()})


def _check_set_pairs(spec: dict, path) -> None:
    """Every ``set:`` list of the executors' or a method's args builds a valid config on every
    preset of the sweep (as its trainings will), before anything runs."""
    from amot_mj.cli import parse_set_pairs
    from amot_mj.config import load_config
    from amot_mj.errors import UsageError

    sections = [("executors", spec.get("executors") or {})] + [
        (f"methods.{m}", v or {}) for m, v in spec["methods"].items()]
    for where, sec in sections:
        pairs = (sec.get("args") or {}).get("set")
        if not pairs:
            continue
        try:
            over = parse_set_pairs(pairs)
            for p in spec["presets"]:
                load_config(p, **over)
        except (UsageError, ConfigError) as err:
            raise ConfigError(f"sweep file {path}: {where}.args.set: {err}") from None


def _check_search(spec: dict, path) -> None:
    from amot_mj.paths import check_plain_name
    from amot_mj.seeds import MAX_TRAIN_SEED

    s = spec["search"]
    if not isinstance(s, dict) or "trials" not in s:
        raise ConfigError(f"sweep file {path}: 'search' must be a mapping with 'trials' "
                          f"(allowed keys {sorted(SEARCH_KEYS)})")
    unknown = sorted(map(str, set(s) - SEARCH_KEYS))
    if unknown:
        raise ConfigError(f"sweep file {path}: unknown search keys {unknown}; allowed "
                          f"{sorted(SEARCH_KEYS)}")
    where = f"sweep file {path}: search"
    if "seed" in s:
        _int_in(f"{where}.seed", s["seed"], 0, MAX_TRAIN_SEED)
    if "sampler_seed" in s:
        _int_in(f"{where}.sampler_seed", s["sampler_seed"], 0, 2 ** 63 - 1)
    if "val_episodes" in s:
        _int_in(f"{where}.val_episodes", s["val_episodes"], 1, MAX_EPISODES)
    if "presets" in s:
        _unique_list(f"{where}.presets", s["presets"],
                     lambda w, x: check_plain_name(x, f"{w}: preset"))
    learned = sorted(set(spec["methods"]) - set(BASE))
    if isinstance(s["trials"], int) and not isinstance(s["trials"], bool):
        if s["trials"] < 1 or "space" not in s or "fraction" not in s or "env_steps" in s:
            raise ConfigError(f"sweep file {path}: a random search needs trials >= 1, 'space' "
                              "and 'fraction' (and no 'env_steps')")
        _int_in(f"{where}.trials", s["trials"], 1, MAX_TRIALS)
        f = s["fraction"]
        if isinstance(f, bool) or not isinstance(f, (int, float)) or not 0 < f <= 1:
            raise ConfigError(f"sweep file {path}: search fraction {f!r} must be in (0, 1]")
        space = s["space"]
        if not isinstance(space, dict) or sorted(space) != learned:
            raise ConfigError(f"sweep file {path}: search space must name exactly the learned "
                              f"methods {learned} (variants take their base method's choice)")
        for m, ranges in space.items():
            if not isinstance(ranges, dict) or not ranges:
                raise ConfigError(f"sweep file {path}: search space of {m} must map argument "
                                  "names to ranges")
            for name, r in ranges.items():
                _check_range(path, m, name, r, ranges)
            _check_space_names(f"{where}.space.{m}", m, ranges)
        for m, trials in draw_trials(s).items():  # every draw is a valid setting of its trainer
            for t, args in enumerate(trials):
                check_trainer_args(f"{where}.space.{m} (trial {t} draws {args})", TRAINER[m],
                                   args)
        _check_bad_presets(spec, s, path)
        return
    if "env_steps" not in s:
        raise ConfigError(f"sweep file {path}: a search with listed trials needs 'env_steps'")
    from amot_mj.cli import MAX_TOTAL_STEPS

    _int_in(f"{where}.env_steps", s["env_steps"], 1, MAX_TOTAL_STEPS)
    trials = s["trials"]
    if not isinstance(trials, dict) or sorted(trials) != learned:
        raise ConfigError(f"sweep file {path}: search trials must name exactly the learned "
                          f"methods {learned} (hrl_bc takes hrl's choice), got "
                          f"{sorted(trials) if isinstance(trials, dict) else trials!r}")
    counts = {m: len(t) if isinstance(t, list) else -1 for m, t in trials.items()}
    if len(set(counts.values())) != 1 or min(counts.values()) < 1:
        raise ConfigError(f"sweep file {path}: every method needs the same number (>= 1) of "
                          f"search trials, a list of argument mappings; got {counts}")
    for m, t in trials.items():
        if not all(isinstance(x, dict) for x in t):
            raise ConfigError(f"sweep file {path}: search trials of {m} must be mappings of "
                              "trainer settings")
        for i, x in enumerate(t):
            check_trainer_args(f"{where}.trials.{m}[{i}]", TRAINER[m], x)
    _check_bad_presets(spec, s, path)


def _check_bad_presets(spec: dict, s: dict, path) -> None:
    bad = sorted(set(s.get("presets", [])) - set(spec["presets"]))
    if bad:
        raise ConfigError(f"sweep file {path}: search presets {bad} are not presets of the sweep")


def _check_space_names(where: str, method: str, ranges: dict) -> None:
    """A search range names a setting of the method's trainer that the sweep does not set."""
    trainer = TRAINER[method]
    fields = trainer_fields(trainer)
    for name in ranges:
        if name not in fields or name in RESERVED[trainer] | RUN_CONTROL:
            raise ConfigError(f"{where}.{name}: {name!r} is not a setting of {describe(trainer)} "
                              "a search may set; known: "
                              f"{sorted(set(fields) - RESERVED[trainer] - RUN_CONTROL)}")


def _check_range(path, method: str, name: str, r, ranges: dict) -> None:
    where = f"sweep file {path}: search range {method}.{name}"
    if not isinstance(r, list) or len(r) < 2 or r[0] not in DISTRIBUTIONS:
        raise ConfigError(f"{where} must be a list [kind, ...] with kind in {DISTRIBUTIONS}, "
                          f"got {r!r}")
    kind, args = r[0], r[1:]
    num = all(isinstance(x, (int, float)) and not isinstance(x, bool) and math.isfinite(x)
              for x in args)
    ok = {"log": num and len(args) == 2 and 0 < args[0] < args[1],
          "uniform": num and len(args) == 2 and args[0] < args[1],
          "horizon": num and len(args) == 3 and 0 < args[0] < args[1] < 1 and 1 <= args[2] <= 100,
          "choice": len(args) >= 1,
          "times": len(args) == 2 and args[0] in ranges and ranges[args[0]][0] != "times"
                   and isinstance(args[1], (int, float)) and not isinstance(args[1], bool)
                   and math.isfinite(args[1]) and 0 < args[1] <= 1000}[kind]
    if not ok:
        raise ConfigError(f"{where} = {r!r} is not a valid {kind} range (log: [log, lo, hi] with "
                          "0 < lo < hi; horizon: [horizon, lo, hi, k] with 0 < lo < hi < 1; "
                          "times: [times, other, factor])")
