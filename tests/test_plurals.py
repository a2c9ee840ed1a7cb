"""Messages say a counted noun in the number its count takes (`amot_mj.text.plural`,
`amot_mj.text.noun_for`), never hedged as ``noun(s)``."""

import ast
import re
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
HEDGE = re.compile(r"\w\(s\)")


def _hedges() -> dict[str, list[int]]:
    """{module: lines} of every f-string of the package with a ``noun(s)`` in its text."""
    out: dict[str, list[int]] = {}
    for path in sorted((ROOT / "amot_mj").rglob("*.py")):
        for node in ast.walk(ast.parse(path.read_text(), filename=str(path))):
            if not isinstance(node, ast.JoinedStr):
                continue
            text = "".join(v.value for v in node.values
                           if isinstance(v, ast.Constant) and isinstance(v.value, str))
            if HEDGE.search(text):
                out.setdefault(str(path.relative_to(ROOT)), []).append(node.lineno)
    return out


def test_no_message_hedges_a_plural():
    hits = _hedges()
    assert not hits, f"noun(s) in an f-string (use amot_mj.text.plural or noun_for): {hits}"


def test_the_words_follow_the_count():
    from amot_mj.text import noun_for, plural

    assert plural(1, "CUDA device") == "1 CUDA device" and plural(0, "block") == "0 blocks"
    assert noun_for(1, "key") == "key" and noun_for(2, "key") == "keys"
    assert noun_for(3, "entry") == "entries" and noun_for(2, "datum", "data") == "data"
