"""A sweep's live progress: the board the tasks tell their steps (`Board`), the live line
(`Status`, `status_line`) and its ETA (`eta`)."""

from __future__ import annotations

import shutil
import sys
import time


class Board:
    """A Ray actor the tasks tell their progress (key -> steps, rate, node)."""

    def __init__(self):
        self.rows: dict[str, dict] = {}

    def report(self, key: str, row: dict) -> None:
        """A running training's newest steps and rate."""
        self.rows[key] = row

    def drop(self, key: str) -> None:
        """A training ended."""
        self.rows.pop(key, None)

    def snapshot(self) -> dict:
        """Every running training's row."""
        return dict(self.rows)


def make_board():
    """The progress board, on the driver's node (it lives as long as the driver)."""
    from amot_mj.extras import import_extra

    ray = import_extra("ray", "cluster", "a sweep's progress board")
    from ray.util.scheduling_strategies import NodeAffinitySchedulingStrategy

    here = ray.get_runtime_context().get_node_id()
    return ray.remote(num_cpus=0, max_restarts=-1)(Board).options(
        scheduling_strategy=NodeAffinitySchedulingStrategy(here, soft=True)).remote()


def _fmt_s(s: float) -> str:
    s = int(round(s))
    return f"{s // 3600}h{s % 3600 // 60:02d}m" if s >= 3600 else f"{s // 60}m{s % 60:02d}s"


def _fmt_n(n: float) -> str:
    return f"{n / 1e6:.1f}M" if n >= 1e6 else f"{n / 1e3:.1f}k" if n >= 1e4 else f"{n:.0f}"


class Status:
    """The live line: trainings done / running / queued, each running training's steps and
    rate, and an ETA from the recorded wall times. Rewritten in place on a terminal; elsewhere
    printed every ``every`` seconds."""

    def __init__(self, log=print, stream=None, every: float = 60.0):
        self.log, self.stream = log, stream or sys.stderr
        self.tty = hasattr(self.stream, "isatty") and self.stream.isatty()
        self.every, self.last, self.shown = every, 0.0, ""

    def say(self, msg: str) -> None:
        """A log line, above the live line."""
        if self.tty and self.shown:
            self.stream.write("\r\x1b[K")
        self.log(msg)
        if self.tty and self.shown:
            self.stream.write(self.shown)
            self.stream.flush()

    def show(self, line: str) -> None:
        """Draw the live line (on a terminal) or print it (at most every ``every`` s)."""
        if self.tty:
            self.shown = line[: shutil.get_terminal_size((160, 20)).columns - 1]
            self.stream.write("\r\x1b[K" + self.shown)
            self.stream.flush()
        elif time.monotonic() - self.last >= self.every:
            self.last = time.monotonic()
            self.log(line)

    def close(self) -> None:
        """Clear the live line."""
        if self.tty and self.shown:
            self.stream.write("\r\x1b[K")
            self.stream.flush()
            self.shown = ""


def eta(queued: list, running: dict, rates: dict, cores: int) -> float | None:
    """Seconds left: each unfinished training's steps left at its own rate (running) or its
    kind's recorded rate (steps per wall second of finished trainings; `Job.kind`), spread
    over ``cores``. A kind with no finished training yet takes the live rate of its running
    ones; None while a queued kind has neither."""
    live = {}
    for job, row in running.values():
        if row.get("rate"):
            live.setdefault(job.kind, []).append(row["rate"])
    total = 0.0
    for job in queued:
        r = rates.get(job.kind) or (sum(live[job.kind]) / len(live[job.kind])
                                    if job.kind in live else None)
        if not r:
            return None
        total += job.total_steps / r
    for job, row in running.values():
        r = row.get("rate") or rates.get(job.kind)
        if not r:
            return None
        total += max(0, job.total_steps - row.get("steps", 0)) / r
    return total / max(1, cores)


def status_line(done: int, running: dict, queued: list, rates: dict, cores: int) -> str:
    """``trainings 3 done, 2 running, 5 queued | key 1.2k/4.0k 31/s, ... | ETA 4m10s``."""
    parts = []
    for key, (job, row) in sorted(running.items()):
        steps = row.get("steps", 0)
        rate = row.get("rate")
        parts.append(f"{key} {_fmt_n(steps)}/{_fmt_n(job.total_steps)}"
                     + (f" {rate:.0f}/s" if rate else ""))
    left = eta(queued, running, rates, cores)
    return (f"trainings {done} done, {len(running)} running, {len(queued)} queued"
            + (" | " + ", ".join(parts) if parts else "")
            + f" | ETA {'?' if left is None else _fmt_s(left)}")
