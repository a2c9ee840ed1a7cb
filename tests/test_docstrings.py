"""The public API's docstrings, as the API reference renders them: Google style, with an
``Args:`` section naming every parameter and a ``Returns:`` (or ``Yields:``) section wherever a
function gives something back. The public API is every module the reference renders
(``::: module`` in docs/api.md): the names in its ``__all__`` (else its public names defined
there), and the public methods of its classes."""

from __future__ import annotations

import ast
import dataclasses
import importlib
import inspect
import re
import textwrap
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


def api_modules() -> list[str]:
    return [line.split()[1] for line in (ROOT / "docs" / "api.md").read_text().splitlines()
            if line.startswith("::: ")]


def public_objects(name: str):
    """(qualified name, object) of the module's public functions and classes."""
    mod = importlib.import_module(name)
    names = getattr(mod, "__all__", None)
    if names is None:
        names = [n for n, v in vars(mod).items() if not n.startswith("_")
                 and getattr(v, "__module__", None) == name]
    for n in names:
        obj = getattr(mod, n)
        if inspect.isfunction(obj) or inspect.isclass(obj):
            yield f"{name}.{n}", obj


def gives_back(fn) -> bool:
    """Whether ``fn`` returns or yields a value: by its annotation, else by its source."""
    ann = inspect.signature(fn).return_annotation
    if ann is not inspect.Signature.empty:
        return ann not in (None, "None", "NoReturn", "typing.NoReturn")
    try:
        tree = ast.parse(textwrap.dedent(inspect.getsource(fn)))
    except (OSError, TypeError, SyntaxError):
        return False
    body = tree.body[0]
    nested = {id(n) for f in ast.walk(body) if f is not body
              and isinstance(f, (ast.FunctionDef, ast.AsyncFunctionDef, ast.Lambda))
              for n in ast.walk(f)}
    return any(id(n) not in nested and (isinstance(n, (ast.Yield, ast.YieldFrom))
               or (isinstance(n, ast.Return) and n.value is not None)) for n in ast.walk(body))


def parameters(fn) -> list[str]:
    return [p for p in inspect.signature(fn).parameters if p not in ("self", "cls")]


def args_section(doc: str) -> str | None:
    m = re.search(r"^Args:\n((?:[ \t]+.*\n?|\n)+)", doc, re.M)
    return None if m is None else m.group(1)


def problems(qual: str, fn, doc: str | None) -> list[str]:
    doc = inspect.cleandoc(doc or "")
    out = []
    params = parameters(fn)
    if params:
        section = args_section(doc)
        if section is None:
            out.append(f"{qual}: no Args section (parameters {params})")
        else:
            named = set(re.findall(r"^\s+\**(\w+)(?:\s*\([^)]*\))?:", section, re.M))
            left = [p for p in params if p not in named]
            if left:
                out.append(f"{qual}: Args does not name {left}")
    if gives_back(fn) and not re.search(r"^(Returns|Yields):", doc, re.M):
        out.append(f"{qual}: no Returns section")
    return out


def shortfalls() -> list[str]:
    out, seen = [], set()
    for name in api_modules():
        for qual, obj in public_objects(name):
            if id(obj) in seen:
                continue
            seen.add(id(obj))
            if inspect.isfunction(obj):
                out += problems(qual, obj, obj.__doc__)
                continue
            init = obj.__dict__.get("__init__")
            protocol = getattr(obj, "_is_protocol", False)  # typing's __init__, not ours
            if inspect.isfunction(init) and not dataclasses.is_dataclass(obj) and not protocol:
                # merged into the class's entry: its Args may sit in either docstring
                doc = (obj.__doc__ or "") + "\n\n" + inspect.cleandoc(init.__doc__ or "")
                out += [p for p in problems(f"{qual}.__init__", init, doc) if "Returns" not in p]
            for attr, member in obj.__dict__.items():
                if attr.startswith("_"):
                    continue
                fn = member.__func__ if isinstance(member, (staticmethod, classmethod)) \
                    else member
                if inspect.isfunction(fn):
                    out += problems(f"{qual}.{attr}", fn, fn.__doc__)
    return out


def test_the_public_api_documents_its_parameters_and_returns():
    found = shortfalls()
    assert not found, f"{len(found)} shortfalls:\n" + "\n".join(found)


def test_the_check_sees_a_missing_section():
    def f(a, b):
        """Summary.

        Args:
            a: one.
        """
        return a

    def g():
        """Summary."""

    assert problems("f", f, f.__doc__) == ["f: Args does not name ['b']", "f: no Returns section"]
    assert problems("g", g, g.__doc__) == []
    assert gives_back(f) and not gives_back(g)
