"""Reading a sweep file: `load_sweep` (the whole file checked against the schema, the search
section (`amot_mj.sweep.search_spec`), and every training's settings against its trainer's
rules)."""

from __future__ import annotations

from pathlib import Path

import yaml

from amot_mj.errors import ConfigError
from amot_mj.sweep.schema import SweepSpec
from amot_mj.sweep.search_spec import check_search, draw_trials  # noqa: F401  (read from here too)
from amot_mj.yaml_text import parse_yaml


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
        check_search(spec, path)
    _check_set_pairs(spec, path)
    _check_trainings(typed)
    return typed


def _check_trainings(spec: SweepSpec) -> None:
    """Every training the sweep can run has settings its trainer accepts (their ``check()``, the
    command line's rules): the executors, the search's trials and the main trainings, these with
    each trial's arguments in turn as the search's choice. ConfigError naming the training."""
    from amot_mj.sweep.jobs import executor_jobs, plan
    from amot_mj.sweep.search_spec import confirm_of
    from amot_mj.sweep.trials import confirm_jobs, search_jobs

    here = Path(".")
    executor_jobs(spec, here)
    if spec.search is None:
        plan(spec, here)
        return
    search_jobs(spec, here)
    trials = draw_trials(spec.search)
    n = min(len(v) for v in trials.values())
    for t in range(n):
        plan(spec, here, {f"{m}/*": {"trial": t, "args": v[t]} for m, v in trials.items()})
    if confirm_of(spec) is not None:  # the confirmations of trials 0, 1, ... as a ranking
        confirm_jobs(spec, here, {m: list(range(n)) for m in trials})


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
