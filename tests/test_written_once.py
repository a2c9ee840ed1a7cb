"""The World's work is written once: the control step, the reset, the observation encoding, the
executor's angle reward (eq. 4-5) and the episode bookkeeping each live in exactly one function
of the package and its scripts. The check reads every module's source, so a second copy anywhere
fails it (the probe below adds one on purpose)."""

from __future__ import annotations

import ast
import re
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]


def _calls(fn: ast.AST) -> set[str]:
    out = set()
    for n in ast.walk(fn):
        if isinstance(n, ast.Call):
            f = n.func
            out.add(f.attr if isinstance(f, ast.Attribute) else getattr(f, "id", ""))
    return out


def _attrs(fn: ast.AST) -> set[str]:
    return {n.attr for n in ast.walk(fn) if isinstance(n, ast.Attribute)}


def _one_minus_ratio(fn: ast.AST) -> bool:
    """``1 - a / b`` (the angle reward's form) anywhere in ``fn``."""
    return any(isinstance(n, ast.BinOp) and isinstance(n.op, ast.Sub)
               and isinstance(n.left, ast.Constant) and n.left.value == 1
               and isinstance(n.right, ast.BinOp) and isinstance(n.right.op, ast.Div)
               for n in ast.walk(fn))


def _adds_to_a_return(fn: ast.AST) -> bool:
    """``ret += ...``, ``self.ep_return += ...``, ``ep_ret[e] += ...``: an episode's return
    accumulated."""
    return any(isinstance(n, ast.AugAssign) and isinstance(n.op, ast.Add)
               and re.search(r"ret(urn)?s?\b", ast.unparse(n.target), re.IGNORECASE)
               for n in ast.walk(fn))


# piece -> (what marks a function as doing it, the one function that does)
PIECES = {
    "the control step": (lambda f: {"clip_setpoints", "walk_targets"} <= _calls(f),
                         "amot_mj/sim/world.py:World.step"),
    "the reset": (lambda f: {"points", "place"} <= _calls(f), "amot_mj/sim/world.py:World.reset"),
    "the observation encoding": (lambda f: {"yaw", "pitch", "dist"} <= _attrs(f)
                                 and any(isinstance(n, ast.BinOp) and isinstance(n.op, ast.Div)
                                         for n in ast.walk(f)),
                                 "amot_mj/encoding.py:encode_rp"),
    "the angle reward (eq. 4-5)": (_one_minus_ratio, "amot_mj/geometry.py:angle_reward"),
    "the episode bookkeeping": (_adds_to_a_return, "amot_mj/envs/common.py:EpisodeTally.add"),
}


def functions(files) -> dict[str, ast.AST]:
    """``path:Qualified.name`` -> the innermost function definitions of every file."""
    out = {}
    for path in files:
        tree = ast.parse(path.read_text(), str(path))
        rel = path.relative_to(ROOT).as_posix() if path.is_relative_to(ROOT) else path.name

        def visit(node, prefix, rel=rel):
            for child in ast.iter_child_nodes(node):
                if isinstance(child, (ast.FunctionDef, ast.AsyncFunctionDef, ast.ClassDef)):
                    name = f"{prefix}{child.name}"
                    if not isinstance(child, ast.ClassDef):
                        out[f"{rel}:{name}"] = child
                    visit(child, f"{name}.", rel)
        visit(tree, "")
    return out


def doers(files) -> dict[str, list[str]]:
    fns = functions(files)
    return {piece: sorted(name for name, fn in fns.items() if marks(fn))
            for piece, (marks, _) in PIECES.items()}


def source_files() -> list[Path]:
    return sorted([*(ROOT / "amot_mj").rglob("*.py"), *(ROOT / "scripts").glob("*.py")])


def test_each_piece_of_the_world_is_written_once():
    found = doers(source_files())
    for piece in PIECES:
        print(f"{piece}: {found[piece]}")
    assert {p: found[p] for p in PIECES} == {p: [home] for p, (_, home) in PIECES.items()}


COPIES = {
    "the control step": "def step(g, w, a):\n    g, _ = clip_setpoints(g, a, 0, 1)\n"
                        "    return walk_targets(w, w, 1.0)\n",
    "the reset": "def reset(self, w):\n    xy = self.draws.points(w, 3)\n"
                 "    self.physics.place(w, 0, xy, 1.0)\n",
    "the observation encoding": "def enc(g, s):\n    return [g.yaw / s, g.pitch / s, g.dist / s]\n",
    "the angle reward (eq. 4-5)": "def r(a, amax):\n    return 1.0 - abs(a) / amax\n",
    "the episode bookkeeping": "class V:\n    def step(self, r):\n        self.ep_return += r\n",
}


@pytest.mark.parametrize("piece", list(COPIES))
def test_a_second_copy_of_a_piece_fails_the_check(piece, tmp_path):
    probe = tmp_path / "probe.py"
    probe.write_text(COPIES[piece])
    found = doers([*source_files(), probe])[piece]
    assert PIECES[piece][1] in found and len(found) == 2, found
    assert [n for n in found if n.startswith("probe.py:")], found
