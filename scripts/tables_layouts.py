"""The tables of a sweep over layouts (``results/<sweep>/table.json``, what
`amot_mj.report.over_layouts` writes), for `scripts/docs_tables.py`: the table, the paired
differences against Ours (HRL), generalist, the Oracle-normalised summary and the reading."""

from __future__ import annotations

from tables_common import _ci, _get, _mean_std, _read, _table

from amot_mj.policies.names import NAMES
from amot_mj.text import plural

SPECIALIST_OF = "hrl"  # the specialist the reference generalist is read against, per preset
RULE = "scripted"  # the untrained rule it must beat zero-shot


def _load(name: str) -> tuple[str, dict]:
    rel = f"results/{name}/table.json"
    d = _read(rel)
    for k in ("columns", "results", "paired", "paired_vs"):
        _get(d, (k,), rel)
    return rel, d


def _cols(d: dict) -> list[str]:
    return [c["name"] for c in d["columns"]]


def _grid(d: dict, section: str, cell) -> str:
    """A method-by-column table of ``d[section]``, each cell written by ``cell``, "-" where a
    row does not fill a column."""
    cols = _cols(d)
    rows = [[NAMES.get(r, r)] + [cell(cells[c]) if c in cells else "-" for c in cols]
            for r, cells in d[section].items()]
    return _table(["method", *cols], rows)


def table(name: str) -> str:
    """Every row's mean ± std over training seeds on every column it fills."""
    rel, d = _load(name)
    return (f"VDM2C (%) on the {d['split']} split, {plural(d['episodes'], 'episode')} per cell "
            "(the same in every row of a column): mean ± std over training seeds of each seed's "
            "mean; a specialist fills the columns of its own layout, the untrained rows have no "
            "seed.\n\n" + _grid(d, "results", _mean_std))


def paired(name: str) -> str:
    """The reference generalist minus every other row, per column: difference [95% CI]."""
    rel, d = _load(name)
    return (f"{NAMES.get(d['paired_vs'], d['paired_vs'])} minus each method, per column: mean "
            "difference [95% CI], hierarchical bootstrap over training seeds and the shared "
            "episodes.\n\n" + _grid(d, "paired", _ci))


def normalised(name: str) -> str:
    """(score - Fixed) / (Oracle - Fixed), the mean over each group of columns."""
    rel, d = _load(name)
    norm = _get(d, ("oracle_normalised",), rel)
    groups = []
    for c in d["columns"]:
        if c["group"] not in groups:
            groups.append(c["group"])
    count = {g: sum(c["group"] == g for c in d["columns"]) for g in groups}
    rows = [[NAMES.get(r, r)] + [f"{v[g]:.3f}" if g in v else "-" for g in groups]
            for r, v in norm.items()]
    return ("Oracle-normalised VDM2C, (score - Fixed) / (Oracle - Fixed), the mean over each "
            "group's columns (0: fixed cameras, 1: the Oracle).\n\n"
            + _table(["method", *[f"{g} ({count[g]})" for g in groups]], rows))


def reading(name: str) -> str:
    """Per column: whether the generalist matches its specialist (a preset: the difference's
    CI contains 0 or lies above it) and whether it beats the scripted rule (CI above 0)."""
    rel, d = _load(name)
    ref, pair = d["paired_vs"], d["paired"]
    rows, matched, beaten, neither = [], [], [], []
    for c in d["columns"]:
        col, group = c["name"], c["group"]
        spec = pair.get(SPECIALIST_OF, {}).get(col)
        rule = pair.get(RULE, {}).get(col)
        matches = None if spec is None else spec[1] <= 0 <= spec[2] or spec[1] > 0
        beats = None if rule is None else rule[1] > 0
        if matches:
            matched.append(col)
        if beats and group == "held-out":
            beaten.append(col)
        if not matches and not beats:
            neither.append(col)
        rows.append([col, group,
                     "-" if spec is None else f"{_ci(spec)}: {'matches' if matches else 'below'}",
                     "-" if rule is None else f"{_ci(rule)}: {'beats' if beats else 'does not'}"])
    held = [c["name"] for c in d["columns"] if c["group"] == "held-out"]
    return (f"{NAMES.get(ref, ref)} against its specialist ({NAMES.get(SPECIALIST_OF)}; it "
            "matches where the 95% CI of the difference contains 0 or lies above it) and against "
            f"the scripted rule (it beats it where the CI lies above 0), on the {d['split']} "
            f"split. It matches its specialist on {len(matched)} of "
            f"{sum(SPECIALIST_OF in pair and c['name'] in pair[SPECIALIST_OF] for c in d['columns'])}"
            f" columns with a specialist, beats the scripted rule on {len(beaten)} of "
            f"{len(held)} held-out layouts, and does neither on "
            f"{', '.join(neither) if neither else 'no column'}.\n\n"
            + _table(["column", "group", "minus its specialist", "minus the scripted rule"], rows))


def layouts_tables(name: str) -> dict:
    """{``<name>:table``, ``:paired``, ``:normalised``, ``:reading``: a function that makes it}."""
    return {f"{name}:table": lambda: table(name), f"{name}:paired": lambda: paired(name),
            f"{name}:normalised": lambda: normalised(name),
            f"{name}:reading": lambda: reading(name)}
