"""Counts in messages take the noun's number: "1 episode", "2 episodes"."""

import re
from pathlib import Path

import pytest

from amot_mj.text import plural, plural_of

ROOT = Path(__file__).resolve().parents[1]


@pytest.mark.parametrize("n,noun,want", [
    (1, "episode", "1 episode"), (0, "episode", "0 episodes"), (2, "episode", "2 episodes"),
    (1, "retry", "1 retry"), (3, "retry", "3 retries"), (2, "mismatch", "2 mismatches"),
    (2, "day", "2 days"), (2, "test episode", "2 test episodes"), ("?", "file", "? files")])
def test_plural(n, noun, want):
    assert plural(n, noun) == want


def test_plural_formats_and_takes_an_irregular_plural():
    assert plural(12500, "step", fmt=",") == "12,500 steps"
    assert plural(1, "datum", "data") == "1 datum" and plural(4, "datum", "data") == "4 data"
    assert plural_of("copy") == "copies" and plural_of("box") == "boxes"


def test_one_evaluation_episode_reads_in_the_singular(capsys):
    from amot_mj.commands.evaluate import main

    main(["--methods", "greedy", "--episodes", "1", "--episode-steps", "5", "--no-progress"])
    out = capsys.readouterr().out
    assert "(1 episode, " in out and "episodes" not in out, out


def test_no_message_puts_a_count_before_a_fixed_plural():
    # "{n} episodes" in an f-string reads "1 episodes" for n = 1: every count goes through plural.
    # The braces before a plural that are not counts: names of splits, kinds and presets.
    not_counts = {"self.name", "diag_where", "where", "sp", "p", "self.split(d)",
                  "self.diagnostics_split(d)", "type(self).__name__", "name"}
    nouns = ("episodes", "steps", "runs", "seeds", "trials", "files", "trainings", "frames",
             "mismatches", "retries", "workers", "worlds", "cores", "presets", "results",
             "cameras", "targets", "occluders", "methods")
    pattern = re.compile(r"\{([^{}:!]+)(?:[:!][^{}]*)?\}( [a-z]+)? (" + "|".join(nouns)
                         + r")\b(?!/)")
    hits = []
    for path in [*(ROOT / "amot_mj").rglob("*.py"), *(ROOT / "scripts").glob("*.py")]:
        for i, line in enumerate(path.read_text().splitlines(), 1):
            for m in pattern.finditer(line):
                if m.group(1).strip() not in not_counts:
                    hits.append(f"{path.relative_to(ROOT)}:{i}: {line.strip()}")
    assert not hits, "\n".join(hits)
    assert pattern.search('f"({n} episodes)"') and not pattern.search('f"{r:.0f} steps/s"')
