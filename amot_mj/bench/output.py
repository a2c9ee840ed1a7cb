"""Printing a benchmark's result: one JSON object (``--json``) or a fixed-width table per mode.

A table is a sequence of columns ``(title, spec)``: ``spec`` is the format spec of the column's
values (``"<30"``, ``"12.0f"``, ``"6.0%"``); the title is right-aligned over numbers and
left-aligned over ``<`` columns, in the spec's width.
"""

from __future__ import annotations

import json
import re

from amot_mj.bench.subjects import COPIES


def header(columns) -> str:
    """The title line of a table of ``columns``."""
    cells = []
    for title, spec in columns:
        width = re.match(r"[<>^]?(\d+)", spec).group(1)
        cells.append(format(title, ("<" if spec.startswith("<") else ">") + width))
    return " ".join(cells)


def row(columns, values) -> str:
    """One line of a table of ``columns``: each of ``values`` in its column's spec."""
    return " ".join(format(v, spec) for (_, spec), v in zip(columns, values, strict=True))


def print_table(columns, rows) -> None:
    """Print the title line of ``columns``, then a line for each of ``rows`` (value tuples)."""
    print(header(columns))
    for values in rows:
        print(row(columns, values))


def nested(res: dict):
    """``(name, key, r)`` for every row ``r`` of a result ``{name: {key: r}}``, in order."""
    for name, rows in res.items():
        for key, r in rows.items():
            yield name, key, r


ENV_COLUMNS = (("environment", "<30"), ("preset", "<8"), ("env steps/s", "12.0f"),
               ("floor steps/s", "14.0f"), ("ratio", "6.2f"), ("IQR", "<12"))
TRAIN_COLUMNS = (("trainer", "<20"), ("copies stepped", "<14"), ("steps/s", "9.0f"),
                 ("speed-up", "9.2f"), ("env", "6.0%"), ("infer", "6.0%"), ("update", "7.0%"),
                 ("same curve", ">11"))
THREADS_COLUMNS = ((f"physics of {COPIES} copies", "<22"), ("preset", "<8"),
                   ("serial us", "10.0f"), ("2 threads us", "13.0f"), ("speed-up", "9.2f"))
SENSING_COLUMNS = (("MultiCameraEnv", "<24"), ("steps/s", "9.0f"), ("/ floor", "8.2f"),
                   ("/ plain env", "12.2f"))
BATCHED_COLUMNS = (("preset", "<6"), ("worlds", "7d"), ("world steps/s", "14.0f"),
                   ("native steps/s", "15.0f"), ("ratio", "7.2f"))


def show_envs(res: dict, a) -> None:
    """Print the environment benchmark ``res`` (env and floor steps per second, their ratio) as a
    table; ``a`` are the command's arguments."""
    print_table(ENV_COLUMNS, ((name, preset, r["steps_per_s"], r["floor_steps_per_s"],
                               r["ratio"], "{:.2f}-{:.2f}".format(*r["ratio_iqr"]))
                              for name, preset, r in nested(res)))


def show_train(res: dict, a) -> None:
    """Print the training benchmark ``res`` (steps per second, speed-up, time shares of env,
    inference and updates, whether the learning curve is the same) as a table."""
    print_table(TRAIN_COLUMNS, ((name, label, r["steps_per_s"], r["speedup"], r["env_share"],
                                 r["inference_share"], r["updates_share"], str(r["same_curve"]))
                                for name, label, r in nested(res)))


def show_threads(res: dict, a) -> None:
    """Print the physics-threads benchmark ``res`` (microseconds per step serial and on 2 threads,
    speed-up) as a table."""
    print_table(THREADS_COLUMNS, ((name, preset, r["serial_us_per_step"],
                                   r["threads_us_per_step"], r["speedup"])
                                  for name, preset, r in nested(res)))


def show_sensing(res: dict, a) -> None:
    """Print the sensing benchmark ``res`` (steps per second and ratios to the floor and to the
    plain env) as a table."""
    print_table(SENSING_COLUMNS, ((name, r["steps_per_s"], r["ratio_to_floor"],
                                   r["ratio_to_plain_env"]) for name, r in res.items()))


WORLD_COLUMNS = (("batch", "<18"), ("preset", "<8"), ("World steps/s", "14.0f"),
                 ("single worlds", "14.0f"), ("single envs", "12.0f"), ("speed-up", "9.2f"),
                 ("IQR", "<11"), ("over envs", "10.2f"))


def show_world(res: dict, a) -> None:
    """Print the World benchmark ``res``: world-steps per second of one World, of the single
    worlds and of the single envs, and the World's speed-up over the single worlds (median and
    IQR of the pairs) and over the single envs."""
    print_table(WORLD_COLUMNS, ((name, preset, r["world_steps_per_s"],
                                 r["single_worlds_steps_per_s"], r["single_envs_steps_per_s"],
                                 r["speedup"], "{:.2f}-{:.2f}".format(*r["speedup_iqr"]),
                                 r["speedup_over_envs"]) for name, preset, r in nested(res)))


def show_batched(res: dict, a) -> None:
    """Print the batched-env benchmark ``res`` per preset and number of worlds (``a.num_worlds``):
    world steps per second against the native env, and MAPPO training steps per second where
    measured."""
    print(header(BATCHED_COLUMNS))
    for preset, rows in res.items():
        for nw in a.num_worlds:
            r = rows[str(nw)]
            print(row(BATCHED_COLUMNS, (preset, nw, r["world_steps_per_s"],
                                        rows["native_steps_per_s"], r["ratio_to_native"])))
        if "mappo" in rows:
            mp = rows["mappo"]
            for nw in a.num_worlds:
                print(f"{row(BATCHED_COLUMNS[:2], (preset, nw))} MAPPO training steps/s "
                      f"{mp[str(nw)]['train_steps_per_s']:.0f} (native MAPPO "
                      f"{mp['native_steps_per_s']:.0f}, ratio {mp[str(nw)]['ratio_to_native']:.2f})")


def print_result(res: dict, show, a) -> None:
    """Print ``res`` as one JSON object (``a.json``) or as ``show(res, a)``'s table."""
    if a.json:
        print(json.dumps(res, indent=2))
    else:  # the tables show the rows; the run's settings (``_threads``) are in the JSON
        show({k: v for k, v in res.items() if not k.startswith("_")}, a)
