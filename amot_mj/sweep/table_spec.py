"""A sweep's ``table`` section: the generalists' comparison over layouts.

A sweep that trains generalists (its ``presets`` are the training distribution,
``train-layouts``) reports one table whose columns are layouts, not its training presets::

    table:
      columns:                        # a layout name, or {name, layout, set}
        - n4m5
        - n5m6-random                 # a held-out layout, zero-shot
        - {name: n6m6-failure, layout: n6m6, set: {camera_failures: 1}}
      specialists:                    # optional: rows trained for one layout each, by another sweep
        sweep: table1_v2              # its run folders: <runs>/table1_v2/seed<s>/...
        presets: [n4m5, n4m6, n4m7, n6m5, n6m6]
        methods: [hrl, mappo, mappo_bc, maddpg]

Every column is evaluated on the same seeds of the protocol's test split (protocol 3: ``test3``)
for every row: the sweep's generalists (each training seed), the specialists on the columns whose
layout they were trained for (each training seed; with a column's events on too), and the
untrained rows (Fixed, Greedy, Scripted, Oracle). `amot_mj.report.over_layouts` evaluates and
tabulates it.
"""

from __future__ import annotations

from dataclasses import dataclass, field

from amot_mj.errors import ConfigError

GENERALIST_METHODS = ("hrl", "mappo", "mappo_bc")  # the sweep methods with a layout-free policy
SPECIALIST_METHODS = ("hrl", "hrl_bc", "mappo", "mappo_bc", "maddpg")
COLUMN_KEYS = {"name", "layout", "set"}


@dataclass(frozen=True)
class Column:
    """One column of the table: a title, the config it loads and the overrides it sets."""

    name: str
    layout: str
    set: dict = field(default_factory=dict)

    def config(self, **over):
        """The column's `amot_mj.config.Config`, with ``over`` (an episode length) on top."""
        from amot_mj.config import load_config

        return load_config(self.layout, **{**self.set, **over})


@dataclass(frozen=True)
class Specialists:
    """The specialist rows: ``methods`` trained by the sweep ``sweep`` on each of ``presets``."""

    sweep: str
    presets: list
    methods: list


@dataclass(frozen=True)
class TableSpec:
    """The ``table`` section, checked."""

    columns: list
    specialists: Specialists | None = None

    @classmethod
    def check(cls, where: str, data, protocol: int, presets: list, methods) -> TableSpec:
        """The `TableSpec` of a sweep file's ``table`` section.

        Args:
            where: The section's place (``"sweep file g.yaml: table"``), every message's prefix.
            data: The section: ``columns`` (a non-empty list) and optional ``specialists``.
            protocol: The sweep's protocol; the table needs protocol 3 (its own test split).
            presets: The sweep's presets; the table needs exactly the training distribution.
            methods: The sweep's methods; each must have a layout-free policy.

        Returns:
            The checked section.

        Raises:
            ConfigError: Naming the key or value: a missing or unknown key, a column whose config
                does not load, two columns of one name, a specialist method or preset unknown.
        """
        from amot_mj.layouts import TRAINING_NAME
        from amot_mj.paths import check_plain_name

        if protocol != 3:
            raise ConfigError(f"{where}: a table over layouts reads its own test split once: set "
                              f"protocol: 3 (got {protocol})")
        if presets != [TRAINING_NAME]:
            raise ConfigError(f"{where}: a table over layouts compares generalists, trained over "
                              f"the training layouts: set presets: [{TRAINING_NAME}] (got "
                              f"{presets})")
        bad = sorted(set(methods) - set(GENERALIST_METHODS))
        if bad:
            raise ConfigError(f"{where}: methods {bad} have no layout-free policy; a table over "
                              f"layouts trains {list(GENERALIST_METHODS)} (the specialists come "
                              "from their own sweep: table.specialists)")
        if not isinstance(data, dict) or set(data) - {"columns", "specialists"} \
                or "columns" not in data:
            raise ConfigError(f"{where} must be a mapping with 'columns' (and optional "
                              f"'specialists'), got {data!r}")
        cols = data["columns"]
        if not isinstance(cols, list) or not cols:
            raise ConfigError(f"{where}.columns must be a non-empty list, got {cols!r}")
        out = []
        for i, c in enumerate(cols):
            w = f"{where}.columns[{i}]"
            if isinstance(c, str):
                c = {"name": c, "layout": c}
            if not isinstance(c, dict) or set(c) - COLUMN_KEYS or not {"name", "layout"} <= set(c):
                raise ConfigError(f"{w} must be a layout name or a mapping {{name, layout, set}}, "
                                  f"got {c!r}")
            check_plain_name(c["name"], f"{w}.name")
            over = c.get("set") or {}
            if not isinstance(over, dict):
                raise ConfigError(f"{w}.set must be a mapping of config fields, got {over!r}")
            col = Column(c["name"], c["layout"], dict(over))
            try:
                col.config()
            except ConfigError as err:
                raise ConfigError(f"{w}: {err}") from None
            out.append(col)
        names = [c.name for c in out]
        dup = sorted({n for n in names if names.count(n) > 1})
        if dup:
            raise ConfigError(f"{where}.columns name {dup} more than once")
        return cls(out, _specialists(f"{where}.specialists", data.get("specialists")))


def _specialists(where: str, data) -> Specialists | None:
    from amot_mj.config import load_config
    from amot_mj.paths import check_plain_name

    if data is None:
        return None
    if not isinstance(data, dict) or set(data) != {"sweep", "presets", "methods"}:
        raise ConfigError(f"{where} must be a mapping {{sweep, presets, methods}}, got {data!r}")
    check_plain_name(data["sweep"], f"{where}.sweep")
    for key, ok in (("presets", None), ("methods", SPECIALIST_METHODS)):
        v = data[key]
        if not isinstance(v, list) or not v or len(set(map(str, v))) != len(v):
            raise ConfigError(f"{where}.{key} must be a non-empty list without repeats, got {v!r}")
        if ok is not None and set(v) - set(ok):
            raise ConfigError(f"{where}.methods {sorted(set(v) - set(ok))} are not sweep methods; "
                              f"use {list(ok)}")
    for p in data["presets"]:
        load_config(p)  # ConfigError names an unknown preset
    return Specialists(data["sweep"], list(data["presets"]), list(data["methods"]))
