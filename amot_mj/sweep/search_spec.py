"""A sweep file's ``search`` section: its checks (`check_search`), its trials (`draw_trials`),
where they run (`search_presets`, `search_seeds`), the confirmation of the best ones at the full
budget (`confirm_of`), and the rules a trial's score holds for (`search_rules`)."""

from __future__ import annotations

import math

from amot_mj.errors import ConfigError
from amot_mj.sweep.schema import (
    BASE,
    DISTRIBUTIONS,
    MAX_EPISODES,
    MAX_TRIALS,
    RESERVED,
    RUN_CONTROL,
    SEARCH_KEYS,
    TRAINER,
    _int_in,
    _is_int,
    _unique_list,
    check_trainer_args,
    describe,
    trainer_fields,
)
from amot_mj.text import plural

__all__ = ["CONFIRM_KEYS", "check_search", "confirm_of", "draw_trials", "keyed",
           "search_presets", "search_rules", "search_seeds"]

CONFIRM_KEYS = ("top", "preset", "seed")


def search_presets(spec) -> list[str]:
    """The presets the search's trials train on (``search.presets``, default every preset of the
    sweep `spec`)."""
    return list(spec.search.get("presets", spec.presets))


def search_seeds(search: dict) -> list[int]:
    """The training seeds of the search's trials.

    Args:
        search: The sweep file's ``search`` section, checked.

    Returns:
        Its ``seeds``, else ``[seed]`` (default ``[0]``).
    """
    return [int(x) for x in search["seeds"]] if "seeds" in search else [int(search.get("seed", 0))]


def keyed(search: dict) -> bool:
    """Whether the trials' run folders and scores are keyed by their training seed and budget
    (``<method>_<preset>_s<seed>_f<fraction>_t<trial>``): a search that gives ``seeds`` or
    ``confirm``. The earlier form (one ``seed``, no ``confirm``) keeps the folders it always had
    (``<method>_<preset>_t<trial>``)."""
    return "seeds" in search or "confirm" in search


def confirm_of(spec) -> dict | None:
    """The search's confirmation of its best trials at the full budget.

    Args:
        spec: The sweep (`amot_mj.sweep.SweepSpec`).

    Returns:
        None without ``search.confirm``; else {``"top"``: trials per method, ``"preset"``:
        where they train (default the first search preset), ``"seed"``: their training seed
        (default the first search seed)}.
    """
    s = spec.search
    if s is None or "confirm" not in s:
        return None
    c = s["confirm"]
    return {"top": int(c["top"]), "preset": c.get("preset", search_presets(spec)[0]),
            "seed": int(c.get("seed", search_seeds(s)[0]))}


def search_rules(spec, episodes: int, split: str) -> dict:
    """What a search's scores hold for: its presets, seeds, budget (``fraction`` or
    ``env_steps``), scoring episodes and split, and its confirmation; a record made under other
    rules is not reused."""
    s = spec.search
    budget = {"fraction": float(s["fraction"])} if "fraction" in s else {
        "env_steps": int(s["env_steps"])}
    return {"presets": search_presets(spec), "seeds": search_seeds(s), **budget,
            "episodes": int(episodes), "split": split, "confirm": confirm_of(spec),
            "protocol": spec.protocol}


def check_search(spec: dict, path) -> None:
    """The sweep file's ``search`` section, in full: its keys, the trials (listed, or a random
    search's ranges, each draw a valid setting of its trainer), the search presets and seeds, and
    the confirmation.

    Args:
        spec: The sweep file's content as parsed from YAML, with a ``search`` key.
        path: The sweep file, named in every message.

    Raises:
        ConfigError: Naming the key: an unknown one, or a value out of range.
    """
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
    if "seed" in s and "seeds" in s:
        raise ConfigError(f"{where}: give seed (one training seed) or seeds (a list of them), "
                          "not both")
    if "seed" in s:
        _int_in(f"{where}.seed", s["seed"], 0, MAX_TRAIN_SEED)
    if "seeds" in s:
        _unique_list(f"{where}.seeds", s["seeds"], lambda w, x: _int_in(w, x, 0, MAX_TRAIN_SEED))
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
        _check_confirm(where, spec, s, s["trials"])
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
    _check_confirm(where, spec, s, min(counts.values()))


def _check_confirm(where: str, spec: dict, s: dict, trials: int) -> None:
    """``confirm: {top, preset, seed}``: ``top`` (required) of the ``trials`` trials, a preset of
    the sweep and a training seed."""
    from amot_mj.paths import check_plain_name
    from amot_mj.seeds import MAX_TRAIN_SEED

    if "confirm" not in s:
        return
    c = s["confirm"]
    if not isinstance(c, dict) or "top" not in c or set(c) - set(CONFIRM_KEYS):
        raise ConfigError(f"{where}.confirm must be a mapping {{top: <trials>, preset: <preset>, "
                          f"seed: <training seed>}} (top required; keys {list(CONFIRM_KEYS)}), "
                          f"got {c!r}")
    if not _is_int(c["top"]) or not 1 <= c["top"] <= trials:
        raise ConfigError(f"{where}.confirm.top = {c['top']!r} must be an integer in 1..{trials} "
                          f"(each method has {plural(trials, 'search trial')})")
    if "preset" in c:
        check_plain_name(c["preset"], f"{where}.confirm.preset")
        if c["preset"] not in spec["presets"]:
            raise ConfigError(f"{where}.confirm.preset {c['preset']!r} is not a preset of the "
                              f"sweep ({', '.join(spec['presets'])})")
    if "seed" in c:
        _int_in(f"{where}.confirm.seed", c["seed"], 0, MAX_TRAIN_SEED)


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


def draw_trials(search: dict) -> dict:
    """{method: [args of trial 0, 1, ...]}: the listed trials, or the random search's draws
    (trial t of every method maps the same uniforms through its own ranges).

    Args:
        search: The sweep file's ``search`` section, checked: ``trials`` a mapping of listed
            trials, or a count with ``space`` (and optional ``sampler_seed``, default 0).

    Returns:
        {method: [{setting: value} of each trial]}; drawn floats are rounded to 4 significant
        digits.
    """
    import numpy as np

    if isinstance(search["trials"], dict):
        return search["trials"]
    out = {}
    for method, ranges in search["space"].items():
        trials = []
        for t in range(search["trials"]):
            u = np.random.default_rng([int(search.get("sampler_seed", 0)), t]).random(16)
            args, i = {}, 0
            for name, (kind, *a) in ranges.items():
                if kind == "times":
                    continue
                x = float(u[i])
                i += 1
                if kind == "log":
                    v = float(np.exp(np.log(a[0]) + x * (np.log(a[1]) - np.log(a[0]))))
                elif kind == "uniform":
                    v = float(a[0] + x * (a[1] - a[0]))
                elif kind == "horizon":  # log(1 - gamma) uniform, then the k-th power
                    lo, hi = np.log(1 - a[1]), np.log(1 - a[0])
                    v = float((1 - np.exp(lo + x * (hi - lo))) ** a[2])
                else:
                    v = a[min(int(x * len(a)), len(a) - 1)]
                args[name] = float(f"{v:.4g}") if isinstance(v, float) else v
            for name, (kind, *a) in ranges.items():
                if kind == "times":
                    args[name] = float(f"{args[a[0]] * a[1]:.4g}")
            trials.append(args)
        out[method] = trials
    return out
