"""The project's tracked text files name no development session or issue number and point at
no folder outside the repository."""

import re
import subprocess
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
PATTERN = r"(^|[^a-z])(sessions?|issues?)[ _#-]{0,2}[0-9]|\.\./shared"
# Files whose remaining hits are cleaned where they are maintained; this set only shrinks.
PENDING: set[str] = set()


def _hits() -> dict[str, list[str]]:
    try:
        out = subprocess.run(["git", "grep", "-nIiE", PATTERN], cwd=ROOT, capture_output=True,
                             text=True, timeout=60)
    except FileNotFoundError:
        pytest.skip("git is not installed")
    if out.returncode not in (0, 1) or not (ROOT / ".git").exists():
        pytest.skip("not a git checkout")
    hits: dict[str, list[str]] = {}
    for line in out.stdout.splitlines():
        path, _, rest = line.partition(":")
        hits.setdefault(path, []).append(rest)
    return hits


def test_no_tracked_file_names_a_session_or_an_issue_or_points_outside():
    hits = _hits()
    new = {p: h for p, h in hits.items() if p not in PENDING}
    assert not new, "\n".join(f"{p}:{h}" for p, hs in new.items() for h in hs)


def test_the_pending_files_still_need_cleaning():
    """A file cleaned of its hits leaves PENDING, so the set only shrinks."""
    cleaned = PENDING - set(_hits())
    assert not cleaned, f"remove from PENDING: {sorted(cleaned)}"


def test_the_pattern_finds_what_it_is_for():
    word, num = "Session", 3  # built here, so that this file holds no hit itself
    for text in (f"{word} {num}", f"{word.lower()}s {num}-5", f"issue {num}",
                 f"results/dev_issue{num}", f"issue_{num}", f"issue #{num}",
                 "see ." + "./shared/DESIGN.md"):
        assert re.search(PATTERN, text, re.IGNORECASE), text
    for text in ("the session's runs, recipe_development", f"tissue{num}", "an issue of 2 kinds"):
        assert not re.search(PATTERN, text, re.IGNORECASE), text
