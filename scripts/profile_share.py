#!/usr/bin/env python
"""Shares of a profile's time: the cumulative time of named functions over the whole run, from a
file that ``python -m cProfile -o FILE`` wrote. The docs' profile figures come from it.

    python -m cProfile -o /tmp/coord.prof -m amot_mj.commands train-coordinator --preset n4m5 \\
        --total-steps 2048 --n-envs 8 --row-context --batch-size 256 --no-progress \\
        --eval-every 1000000 --checkpoint-every 1000000 --runs-dir /tmp/prof
    python scripts/profile_share.py /tmp/coord.prof ppo.py:184 run_backward sb3_envs.py:100

Each pattern is matched against ``file:line(function)`` of the profile's entries and must match
exactly one, so that no time is counted twice; the whole run is 100%, or the entry ``--of`` names.
"""

from __future__ import annotations

import sys
from dataclasses import dataclass

from amot_mj.cli import arg, parse, run_main


@dataclass
class Args:
    """Cumulative time of each named function, and its share of the profiled run."""

    profile: str = arg(help="a profile written by python -m cProfile -o FILE")
    patterns: list[str] = arg(help="substrings of file:line(function), each naming one entry")
    of: str | None = arg(None, "a pattern whose entry is 100%% (default: the whole run)")


def _name(key) -> str:
    file, line, func = key
    return f"{file}:{line}({func})"


def main(argv=None) -> list[tuple[str, float, float]]:
    a = parse(Args, argv)
    import pstats

    from amot_mj.errors import UsageError

    try:
        stats = pstats.Stats(a.profile).stats  # marshal data: loading it runs no code
    except (OSError, EOFError, ValueError, TypeError) as e:
        raise UsageError(f"{a.profile}: not a profile written by python -m cProfile -o FILE "
                         f"({e})") from None

    def entry(pattern: str):
        hits = [k for k in stats if pattern in _name(k)]
        if len(hits) != 1:
            found = "; ".join(_name(k) for k in hits[:5]) or "none"
            raise UsageError(f"pattern {pattern!r} matches {len(hits)} entries of the profile "
                             f"(want exactly one; found: {found}): make it longer")
        return _name(hits[0]), stats[hits[0]][3]

    whole, total = (entry(a.of) if a.of else
                    ("the whole run", max(cum for _, _, _, cum, _ in stats.values())))
    rows = [(name, cum, cum / total) for name, cum in map(entry, a.patterns)]
    print(f"{a.profile}: {total:.2f} s = 100% ({whole})")
    for name, cum, share in rows:
        print(f"{100 * share:5.1f}%  {cum:8.2f} s  {name}")
    return rows


if __name__ == "__main__":
    sys.exit(run_main(main))
