"""The helpers every docs table shares: reading the committed JSON, markdown tables, the cells.

Part of `scripts/docs_tables.py` (which writes the tables into the pages), with
`tables_sweep.py` (Table I of any sweep) and `tables_other.py` (reconstruction, ablations,
benchmarks, times).
"""

from __future__ import annotations

import json
from pathlib import Path

from amot_mj.policies.names import ORDER  # the methods' column order

ROOT = Path(__file__).resolve().parents[1]

# The reconstruction metrics of table1.json: section -> (label, unit, format)
METRICS = {"rmse": ("RMSE", "m", ".3f"), "median_error": ("median error", "m", ".3f"),
           "within": ("within 0.5 m", "%", ".1f")}

class TableError(ValueError):
    """A page or a JSON file does not hold what its table needs."""


def _read(rel: str) -> dict:
    path = ROOT / rel
    try:
        return json.loads(path.read_text())
    except FileNotFoundError:
        raise TableError(f"{rel} is missing: rerun what writes it or drop its table") from None
    except json.JSONDecodeError as err:
        raise TableError(f"{rel} is not valid JSON ({err})") from None


def _get(d: dict, keys: tuple, where: str):
    for k in keys:
        if not isinstance(d, dict) or k not in d:
            raise TableError(f"{where}: no key {'/'.join(map(str, keys))!r}")
        d = d[k]
    return d


def _table(head: list[str], rows: list[list[str]]) -> str:
    lines = ["| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
    lines += ["| " + " | ".join(r) + " |" for r in rows]
    return "\n".join(lines)


def _mean_std(cell: dict, fmt: str = ".2f") -> str:
    v = [float(x) for x in cell["seed_means"]]
    mean = sum(v) / len(v)
    std = (sum((x - mean) ** 2 for x in v) / (len(v) - 1)) ** 0.5 if len(v) > 1 else 0.0
    return f"{mean:{fmt}} ± {std:{fmt}}"


def _ci(triple, fmt: str = "+.2f") -> str:
    mean, low, high = triple
    return f"{mean:{fmt}} [{low:{fmt}}, {high:{fmt}}]"


def _columns(per_preset: dict, keep=lambda v: True) -> list[str]:
    """Method keys over all presets, known methods first, then the rest as they appear."""
    seen = []
    for row in per_preset.values():
        seen += [k for k, v in row.items() if keep(v) and k not in seen]
    return [m for m in ORDER if m in seen] + [m for m in seen if m not in ORDER]


def _is_method(v) -> bool:
    return isinstance(v, dict) and "seed_means" in v
