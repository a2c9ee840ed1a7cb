"""Structure: the layer order of the package, read from the source (every import, top-level or
inside a function), no import circles, module sizes; one atomic writer; one progress logger;
what importing the package and evaluating a method load."""

from __future__ import annotations

import ast
import subprocess
import sys
from functools import cache
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
PKG = ROOT / "amot_mj"

# The floors of the package, lowest first: a module may import from its own floor and the floors
# below it, never from one above. An entry names a module or a package (all of its modules);
# the longest entry that matches a module decides its floor.
LAYERS: tuple[tuple[str, ...], ...] = (
    ("errors", "extras", "text", "paths", "stats", "assets", "_gl", "devices", "values",
     "threads"),  # the ground
    # the config and its parts (layouts, occluders); cli: argument dataclasses, checks, run_main
    ("layouts", "occluders", "config", "config_files", "seeds", "io", "yaml_text", "weights", "locks", "storage", "cli", "cli_help"),
    # run plumbing under every trainer: run folders, progress logs, checkpoints, worker pipes
    ("runtime",),
    ("geometry",),  # pure array geometry
    ("metrics", "encoding"),  # the metric registry; action and observation encoding
    ("reconstruction", "control"),  # detections and triangulation; scripted control
    ("sim",),  # the World: one step, reset and sensing over the host and MuJoCo Warp backends
    ("drawing",),  # drawing an arena (what an env's render() uses)
    ("envs",),
    ("policies",),  # the policies and the networks they act with (inference only)
    ("evaluate",),
    ("train",),  # the trainers: SB3 phases, imitation, factored coordinator
    ("marl",),  # the MARL trainers (MAPPO, MADDPG) and their vectorised copies
    ("trainers",),  # every trainer as a function of its settings (the commands, a sweep's tasks)
    ("bench",),  # the benchmark: the envs, batches and trainers it measures are all below
    ("render",),  # recording a rollout, replay, video, Rerun (above evaluate and policies)
    ("cluster",),  # a sweep's Ray tasks: train, upload, evaluate
    ("sweep", "report"),
    ("commands", ""),  # the command line; "" is the package itself (amot_mj/__init__)
)
MAX_LINES = 400


@cache
def modules() -> dict[str, Path]:
    out = {}
    for p in sorted(PKG.rglob("*.py")):
        parts = list(p.relative_to(ROOT).with_suffix("").parts)
        if parts[-1] == "__init__":
            parts = parts[:-1]
        out[".".join(parts)] = p
    return out


def _dynamic_import(node: ast.AST) -> str | None:
    """The module an ``importlib.import_module(...)`` or ``__import__(...)`` call names: its
    constant argument, or the constant prefix of a computed one (``"amot_mj.commands." + x``,
    ``f"amot_mj.commands.{x}"``: the package ``amot_mj.commands``)."""
    if not isinstance(node, ast.Call) or not node.args:
        return None
    f = node.func
    name = f.attr if isinstance(f, ast.Attribute) else getattr(f, "id", None)
    if name not in ("import_module", "__import__"):
        return None
    arg = node.args[0]
    if isinstance(arg, ast.BinOp) and isinstance(arg.op, ast.Add):
        arg = arg.left
    if isinstance(arg, ast.JoinedStr):
        arg = arg.values[0] if arg.values else None
    if isinstance(arg, ast.Constant) and isinstance(arg.value, str):
        return arg.value.rstrip(".") or None
    return None


def imports(name: str) -> list[tuple[str, int]]:
    """(module imported, line) for every amot_mj import of module ``name``, anywhere in it:
    ``import`` statements and the modules that ``importlib`` / ``__import__`` calls name."""
    path = modules()[name]
    package = name if path.name == "__init__.py" else name.rpartition(".")[0]
    found = []
    for node in ast.walk(ast.parse(path.read_text(), str(path))):
        if isinstance(node, ast.Import):
            found += [(a.name, node.lineno) for a in node.names]
        elif isinstance(node, ast.ImportFrom):
            if node.level:
                base = package.split(".")[:len(package.split(".")) - node.level + 1]
                mod = ".".join(base + ([node.module] if node.module else []))
            else:
                mod = node.module
            for a in node.names:  # `from amot_mj import seeds` imports the module amot_mj.seeds
                full = f"{mod}.{a.name}"
                found.append((full if full in modules() else mod, node.lineno))
        elif (dyn := _dynamic_import(node)) is not None:
            found.append((dyn, node.lineno))
    return [(m, line) for m, line in found if m == "amot_mj" or m.startswith("amot_mj.")]


def floor(name: str) -> int:
    rel = name[len("amot_mj."):] if name != "amot_mj" else ""
    best, where = -1, None
    for i, entries in enumerate(LAYERS):
        for e in entries:
            if (rel == e or rel.startswith(e + ".") or e == "") and len(e) > best:
                best, where = len(e), i
    assert where is not None, f"{name} is on no floor of LAYERS"
    return where


def upward_imports() -> list[str]:
    out = []
    for name in modules():
        for dep, line in imports(name):
            if floor(dep) > floor(name):
                out.append(f"{name}:{line} imports {dep} "
                           f"(floor {floor(dep)} above its own {floor(name)})")
    return out


def circles() -> list[list[str]]:
    """The strongly connected components of the module import graph with more than one module
    (Tarjan's algorithm)."""
    graph = {n: sorted({d for d, _ in imports(n) if d in modules() and d != n}) for n in modules()}
    index, low, stack, on, out = {}, {}, [], set(), []

    def visit(v):
        index[v] = low[v] = len(index)
        stack.append(v)
        on.add(v)
        for w in graph[v]:
            if w not in index:
                visit(w)
                low[v] = min(low[v], low[w])
            elif w in on:
                low[v] = min(low[v], index[w])
        if low[v] == index[v]:
            comp = []
            while True:
                w = stack.pop()
                on.discard(w)
                comp.append(w)
                if w == v:
                    break
            if len(comp) > 1:
                out.append(sorted(comp))

    for v in graph:
        if v not in index:
            visit(v)
    return out


def oversized() -> dict[str, int]:
    """The modules of the package and the scripts over `MAX_LINES` lines."""
    files = {**modules(), **{f"scripts/{p.name}": p for p in (ROOT / "scripts").glob("*.py")}}
    sizes = {n: len(p.read_text().splitlines()) for n, p in files.items()}
    return {n: k for n, k in sorted(sizes.items()) if k > MAX_LINES}


def folders_across_floors() -> dict[str, list[int]]:
    """Every sub-package whose modules sit on more than one floor (the package's own top level
    holds modules of every floor by design)."""
    floors: dict[str, set[int]] = {}
    for name, path in modules().items():
        folder = name if path.name == "__init__.py" else name.rpartition(".")[0]
        if folder != "amot_mj":
            floors.setdefault(folder, set()).add(floor(name))
    return {f: sorted(v) for f, v in floors.items() if len(v) > 1}


def test_layer_order_circles_and_sizes():
    up, loops, big, split = upward_imports(), circles(), oversized(), folders_across_floors()
    print(f"\n{len(modules())} modules: {len(up)} imports up the layer order, {len(loops)} "
          f"circles, {len(split)} folders across floors, {len(big)} modules over {MAX_LINES} "
          f"lines {big}")
    assert not up, "\n".join(up)
    assert not loops, loops
    assert not split, f"folders with modules on several floors: {split}"
    assert not big, f"modules over {MAX_LINES} lines: {big}"


def test_every_module_is_on_a_floor_and_the_checks_can_fail(tmp_path, monkeypatch):
    for name in modules():
        floor(name)  # raises for a module LAYERS does not place
    # a module of sim/ on a floor of its own would split its folder
    monkeypatch.setitem(globals(), "LAYERS", LAYERS + (("sim.world",),))
    assert list(folders_across_floors()) == ["amot_mj.sim"]
    monkeypatch.undo()
    assert folders_across_floors() == {}
    assert floor("amot_mj.geometry") < floor("amot_mj.metrics") < floor("amot_mj.sim.core")
    assert floor("amot_mj.drawing.frames") < floor("amot_mj.envs") < floor("amot_mj.render.video")
    assert floor("amot_mj.policies.networks") < floor("amot_mj.marl.mappo")
    assert floor("amot_mj.runtime.workers") < floor("amot_mj.train") < floor("amot_mj.marl")
    assert floor("amot_mj.marl.mappo") < floor("amot_mj.bench.train") < floor("amot_mj.commands.bench")
    # the reader sees imports inside functions and relative ones, and finds a circle
    probes = {"amot_mj.sim.probe": "def f():\n    from amot_mj import envs\n"
                                   "    from .. import sweep\n    from . import probe2\n"
                                   "    importlib.import_module('amot_mj.render.' + x)\n",
              "amot_mj.sim.probe2": "import amot_mj.sim.probe\n"}
    mods = modules()
    for name, src in probes.items():
        mods[name] = tmp_path / f"{name}.py"
        mods[name].write_text(src)
    try:
        assert [m for m, _ in imports("amot_mj.sim.probe")] == ["amot_mj.envs", "amot_mj.sweep",
                                                                "amot_mj.sim.probe2",
                                                                "amot_mj.render"]
        assert len([u for u in upward_imports() if "probe" in u]) == 3
        assert circles() == [["amot_mj.sim.probe", "amot_mj.sim.probe2"]]
    finally:
        for name in probes:
            del mods[name]


@pytest.mark.parametrize("module", ["sim/world.py", "sim/host.py", "envs/warp.py", "sim/warp.py",
                                    "marl/team_envs.py", "bench/floors.py"])
def test_the_backends_use_only_what_the_simulation_makes_public(module):
    """The World, its backends, the Warp env, the MARL copies and the bench's floors run the core
    through public methods: no attribute with a leading underscore of anything but ``self``
    itself (``sim._x``, ``e._rp`` and ``self.physics._x`` fail)."""
    tree = ast.parse((PKG / module).read_text())
    private = sorted({f"{ast.unparse(n.value)}.{n.attr}" for n in ast.walk(tree)
                      if isinstance(n, ast.Attribute) and n.attr.startswith("_")
                      and not n.attr.startswith("__")
                      and not (isinstance(n.value, ast.Name) and n.value.id == "self")})
    assert not private, private


# the arithmetic of sensing and of the target walk: written once, in geometry and sim/core
SENSING_CALLS = {"arctan2", "atan2", "arccos", "acos", "einsum", "vector_norm", "sqrt", "minimum",
                 "maximum", "clip", "clamp"}


@pytest.mark.parametrize("module", ["sim/simulation.py", "sim/world.py", "sim/host.py",
                                    "envs/warp.py",
                                    "sim/warp.py", "envs/multi_camera.py"])
def test_no_copy_of_the_step_or_sensing_arithmetic(module):
    """The simulation, the World and the Warp backend call the core for the setpoint clip, the
    target walk and the sensing; none of them computes angles, norms or clips of its own (the
    exceptions: the occluders' rays measure each segment's length, `line_of_sight`, and the
    device's random grid pose clamps its draw to the limits)."""
    tree = ast.parse((PKG / module).read_text())
    calls = sorted({f"{n.func.attr}@{n.lineno}" for n in ast.walk(tree)
                    if isinstance(n, ast.Call) and isinstance(n.func, ast.Attribute)
                    and n.func.attr in SENSING_CALLS})
    allowed = {"sim/host.py": {"norm"}, "sim/warp.py": {"clamp"}}.get(module, set())
    assert [c for c in calls if c.split("@")[0] not in allowed] == [], calls


def modules_after(code: str) -> set[str]:
    out = subprocess.run([sys.executable, "-c", code + "\nimport sys\nprint(' '.join(sys.modules))"],
                         capture_output=True, text=True, cwd=ROOT, timeout=120,
                         env={"MUJOCO_GL": "egl", "PATH": "/usr/bin:/bin"})
    assert out.returncode == 0, out.stderr
    return set(out.stdout.split())


def test_config_loads_no_env_frameworks():
    mods = modules_after("import amot_mj.config\namot_mj.config.load_config('n6m6')")
    assert not {"gymnasium", "pettingzoo", "dm_control", "torch", "stable_baselines3"} & mods


def test_package_import_is_light_and_api_still_works():
    mods = modules_after("import amot_mj")
    assert not {"gymnasium", "pettingzoo", "dm_control"} & mods
    mods = modules_after("import amot_mj\namot_mj.make_policy('greedy', "
                         "amot_mj.MultiCameraEnv('n4m5'))")
    assert {"gymnasium", "pettingzoo"} <= mods


@pytest.mark.parametrize("algo", ["mappo", "maddpg", "hrl"])
def test_evaluating_a_trained_method_imports_no_training_code(algo):
    mods = modules_after("from amot_mj.evaluate import evaluate\n"
                         f"evaluate('n4m5', '{algo}', episodes=1, progress=False)")
    assert not {m for m in mods if m.startswith(("amot_mj.train", "amot_mj.marl.common",
                                                  "amot_mj.marl.mappo", "amot_mj.marl.maddpg"))}
    if algo != "hrl":  # SB3 (which the hierarchy's networks come from) imports it itself
        assert "torch.utils.tensorboard" not in mods


def sources():
    return [p for d in ("amot_mj", "scripts") for p in (ROOT / d).rglob("*.py")]


def file_moves(tree: ast.AST) -> list[int]:
    """Lines that move or rename a file: os.replace / os.rename / shutil.move, or a one-argument
    ``.replace(target)`` / ``.rename(target)`` (pathlib; str.replace takes two)."""
    lines = []
    for node in ast.walk(tree):
        if not (isinstance(node, ast.Call) and isinstance(node.func, ast.Attribute)):
            continue
        f = node.func
        owner = f.value.id if isinstance(f.value, ast.Name) else None
        if (owner in ("os", "shutil") and f.attr in ("replace", "rename", "renames", "move")) \
                or (f.attr in ("replace", "rename") and len(node.args) == 1 and not node.keywords):
            lines.append(node.lineno)
    return lines


def test_one_atomic_writer():
    hits = [str(p.relative_to(ROOT)) for p in sources() if file_moves(ast.parse(p.read_text()))]
    assert hits == ["amot_mj/io.py"], hits
    probe = "import shutil\nshutil.move(a, b)\nPath(t).replace(p)\n'x'.replace('a', 'b')\n"
    assert file_moves(ast.parse(probe)) == [2, 3]


def progress_appends(tree: ast.AST) -> bool:
    """A module that names the file progress.csv (a string constant, not a comment or a
    docstring) and opens a file for appending (open(..., "a") or Path.open("a"))."""
    if not any(isinstance(c, ast.Constant) and isinstance(c.value, str)
               and c.value.endswith("progress.csv") and " " not in c.value
               for c in ast.walk(tree)):
        return False
    for node in ast.walk(tree):
        if isinstance(node, ast.Call):
            f = node.func
            name = f.id if isinstance(f, ast.Name) else getattr(f, "attr", None)
            modes = [a.value for a in node.args + [k.value for k in node.keywords]
                     if isinstance(a, ast.Constant) and isinstance(a.value, str)]
            if name == "open" and any(m.startswith("a") for m in modes):
                return True
    return False


# modules that read progress.csv and append to other files (a sweep task's log), checked by hand
READS_PROGRESS_APPENDS_ELSEWHERE = {"amot_mj/cluster/tasks.py"}


def test_one_progress_logger():
    writers = [str(p.relative_to(ROOT)) for p in sources()
               if progress_appends(ast.parse(p.read_text()))
               and str(p.relative_to(ROOT)) not in READS_PROGRESS_APPENDS_ELSEWHERE]
    assert writers == ["amot_mj/runtime/progress.py"], writers
    probe = "def log(d):\n    with (d / 'progress.csv').open(mode='a') as f:\n        f.write('')\n"
    assert progress_appends(ast.parse(probe))
    from amot_mj.marl import common
    from amot_mj.runtime.progress import ProgressLog

    assert common.Progress is ProgressLog
