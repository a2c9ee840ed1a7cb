"""``--eval``: the evaluation of every method under three thread settings, side by side.

Each setting runs ``amot-mj evaluate`` over every method in a fresh process (torch reads its
thread count when it starts): torch's own default (one thread per core: ``--threads C``), the
package's default (no option, ``OMP_NUM_THREADS`` unset: `amot_mj.threads`) and one thread
(``OMP_NUM_THREADS=1``). The settings alternate, ``--eval-rounds`` times, so a noisy stretch of
a shared machine hits them alike; each method's figure is the median of its rounds' own
evaluation wall time (``wall_s`` of the evaluation's JSON: the episodes, not the start-up).
"""

from __future__ import annotations

import os
import subprocess
import sys
import tempfile
from pathlib import Path

import numpy as np

from amot_mj.bench.subjects import cases
from amot_mj.io import read_json
from amot_mj.text import plural
from amot_mj.threads import ENV


def cores() -> int:
    """The cores this process may run on (torch's default thread count)."""
    try:
        return len(os.sched_getaffinity(0))
    except AttributeError:  # pragma: no cover - not Linux
        return os.cpu_count() or 1


def settings() -> dict[str, tuple[list[str], dict]]:
    """label -> (options before the subcommand, environment changes; None: unset)."""
    c = cores()
    return {f"torch default ({plural(c, 'thread')})": (["--threads", str(c)], {ENV: None}),
            "amot-mj default": ([], {ENV: None}),
            "one thread": ([], {ENV: "1"})}


def _evaluate(options: list[str], env_changes: dict, a, out: Path) -> dict[str, float]:
    env = dict(os.environ)
    for k, v in env_changes.items():
        if v is None:
            env.pop(k, None)
        else:
            env[k] = v
    cmd = [sys.executable, "-m", "amot_mj.commands", *options, "evaluate", "--preset",
           a.eval_preset, "--methods", *a.eval_methods, "--episodes", str(a.eval_episodes),
           "--out", str(out), "--no-progress"]
    res = subprocess.run(cmd, env=env, capture_output=True, text=True, check=False)
    if res.returncode:
        raise RuntimeError(f"evaluation failed ({' '.join(cmd)}):\n{res.stderr[-2000:]}")
    rows = read_json(out, "evaluation output", ("results",))["results"]
    return {r["method"]: float(r["wall_s"]) for r in rows}


def bench_eval(a) -> dict:
    """{method: {setting: median evaluation seconds}} plus each setting's ratio to one thread
    (see the module doc)."""
    runs: dict[str, dict[str, list[float]]] = {}
    with tempfile.TemporaryDirectory() as tmp:
        rounds = [(r, label, how) for r in range(a.eval_rounds)
                  for label, how in settings().items()]
        for r, label, (options, env_changes) in cases(rounds, a, "eval"):
            walls = _evaluate(options, env_changes, a, Path(tmp) / f"r{r}.json")
            for method, wall in walls.items():
                runs.setdefault(method, {}).setdefault(label, []).append(wall)
    out = {}
    for method, by_setting in runs.items():
        med = {label: float(np.median(v)) for label, v in by_setting.items()}
        one = med["one thread"]
        out[method] = {label: {"wall_s": w, "rounds": by_setting[label], "over_one_thread": w / one}
                       for label, w in med.items()}
    return {"preset": a.eval_preset, "episodes": a.eval_episodes, "rounds": a.eval_rounds,
            "cores": cores(), "results": out}


def show_eval(res: dict, a) -> None:
    """Print ``res`` of `bench_eval`: each method's evaluation seconds under each setting and
    the ratio of each to one thread."""
    labels = list(settings())
    width = max(len(x) for x in labels)
    print(f"evaluation of {plural(res['episodes'], 'episode')} on {res['preset']}, median of "
          f"{plural(res['rounds'], 'alternating round')} ({plural(res['cores'], 'core')}); "
          "seconds (x one thread)")
    print(f"{'method':<10} " + " ".join(f"{x:>{width}}" for x in labels))
    for method, rows in res["results"].items():
        cells = [f"{rows[x]['wall_s']:.2f} s (x{rows[x]['over_one_thread']:.2f})" for x in labels]
        print(f"{method:<10} " + " ".join(f"{c:>{width}}" for c in cells))
