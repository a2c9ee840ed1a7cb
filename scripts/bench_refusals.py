#!/usr/bin/env python
"""Time every hostile input's refusal in a fresh interpreter: its wall time, CPU time and peak
memory above a bare interpreter's (``python -c pass``), against 1 s and 200 MB.

    python scripts/bench_refusals.py                                 # the table
    python scripts/bench_refusals.py --json results/bench_refusals.json
    python scripts/bench_refusals.py --only storage                  # the cases naming it

Every case of ``scripts/refusal_cases.py`` runs as its own child, started by a bare interpreter;
``os.wait4`` gives the child's peak resident set size (that of its own children included) and
its CPU time (which, unlike the wall time, a busy machine hardly changes), and the median peak
of ``python -c pass`` is taken away. A case passes when it is refused as it should be (exit
status 2 and one ``error:`` line, or the project's error for a library call, naming what it
``says``) within `LIMIT_S` (or the case's own limit: 5 s for a remote storage's probe) and
`LIMIT_MB`. The files the cases read are made first (``make_files``). Run it on an idle
machine: the times include a whole interpreter start. A library case given as ``[setup, call]``
(a call whose argument must be built first, such as an env for ``make_policy``) is timed without
its setup, whose seconds the child prints and the record keeps (``setup_s``). Exit status 1 when a case is not refused
or is over a limit.
"""

from __future__ import annotations

import os
import statistics
import subprocess
import sys
import tempfile
from dataclasses import dataclass
from pathlib import Path

from refusal_cases import ROOT, cases, make_files

from amot_mj.cli import arg, parse, run_main

LIMIT_S = 1.0  # wall seconds of one refusal, interpreter start included
LIMIT_MB = 200.0  # peak memory above a bare interpreter's

# a library call in a child: exit 2 with one line for the project's error, 1 for any other.
# A case given as [setup, call] first runs its setup (building the call's arguments, such as
# an env) and prints the seconds it took: they are not the refusal's.
LIB = """import sys, time
if len(sys.argv) > 2:
    t = time.perf_counter()
    exec(sys.argv[1])
    print(f"setup_s {time.perf_counter() - t:.6f}", flush=True)
try:
    exec(sys.argv[-1])
except BaseException as err:
    from amot_mj.errors import AmotError
    print(type(err).__name__ + ": " + " ".join(str(err).split())[:2000], file=sys.stderr)
    sys.exit(2 if isinstance(err, AmotError) else 1)
print("accepted")
"""


# The child is started by a bare interpreter: a child forked from this process would count
# this process's memory (torch, the made files) in its peak until it execs.
LAUNCH = """import json, os, subprocess, sys, time
out = open(sys.argv[1], "w") if sys.argv[1] != "-" else subprocess.DEVNULL
err = open(sys.argv[2], "w")
t0 = time.perf_counter()
proc = subprocess.Popen(sys.argv[3:], stdout=out, stderr=err, stdin=subprocess.DEVNULL)
_, status, usage = os.wait4(proc.pid, 0)
print(json.dumps({"rc": os.waitstatus_to_exitcode(status), "wall_s": time.perf_counter() - t0,
                  "rss_mb": usage.ru_maxrss / 1024, "cpu_s": usage.ru_utime + usage.ru_stime}))
"""


def _run(argv: list[str], cwd: Path, stdout: str = "-") -> tuple[int, float, float, float, str]:
    """(exit status, wall seconds, peak RSS in MB, CPU seconds, stderr) of one child, whose
    stdout goes to the file ``stdout`` ('-': nowhere)."""
    import json

    env = {**os.environ, "PYTHONPATH": os.pathsep.join([str(ROOT), os.environ.get(
        "PYTHONPATH", "")]).rstrip(os.pathsep), "MUJOCO_GL": os.environ.get("MUJOCO_GL", "egl")}
    for key in ("AWS_ACCESS_KEY_ID", "AWS_SECRET_ACCESS_KEY", "GOOGLE_APPLICATION_CREDENTIALS"):
        env.pop(key, None)
    with tempfile.NamedTemporaryFile("r", suffix=".err") as err:
        res = subprocess.run([sys.executable, "-c", LAUNCH, stdout, err.name, *argv], cwd=cwd,
                             env=env, capture_output=True, text=True, timeout=600)
        if res.returncode != 0:
            raise RuntimeError(f"the launcher failed: {res.stderr[-500:]}")
        rec = json.loads(res.stdout)
        return rec["rc"], rec["wall_s"], rec["rss_mb"], rec["cpu_s"], Path(err.name).read_text()


def baseline(cwd: Path, n: int = 5) -> dict:
    """The median wall time and peak RSS of ``python -c pass`` here."""
    runs = [_run([sys.executable, "-c", "pass"], cwd) for _ in range(n)]
    return {"wall_s": statistics.median(r[1] for r in runs),
            "rss_mb": statistics.median(r[2] for r in runs),
            "cpu_s": statistics.median(r[3] for r in runs)}


def run_case(case, d: Path, base: dict) -> dict:
    """One case in a child: its record (see the module text)."""
    cid, kind, payload, says, *limit = case
    limit_s = limit[0] if limit else LIMIT_S
    fill = (lambda x: x.replace("{d}", str(d))) if isinstance(payload, str) else \
        (lambda x: [a.replace("{d}", str(d)) for a in x])
    payload = fill(payload)
    if kind == "lib":
        argv = [sys.executable, "-c", LIB, *([payload] if isinstance(payload, str) else payload)]
    elif kind == "script":
        argv = [sys.executable, str(ROOT / "scripts" / f"{payload[0]}.py"), *payload[1:]]
    else:
        argv = [sys.executable, "-m", "amot_mj.commands", *payload]
    with tempfile.NamedTemporaryFile("r", suffix=".out") as out:
        rc, wall, rss, cpu, err = _run(argv, d, "/dev/full" if kind == "cmd>full" else
                                       out.name if kind == "lib" else "-")
        said = Path(out.name).read_text().split() if kind == "lib" else []
    setup = float(said[said.index("setup_s") + 1]) if "setup_s" in said else 0.0
    lines = err.strip().splitlines()
    refused = rc == 2 and len(lines) == 1 and says in lines[0] and (
        kind == "lib" or lines[0].startswith("error: "))
    extra = max(0.0, rss - base["rss_mb"])
    return {"case": cid, "kind": kind, "refused": refused, "exit": rc, "wall_s": round(wall, 3),
            "setup_s": round(setup, 3), "cpu_s": round(cpu, 3), "rss_mb": round(rss, 1),
            "above_start_mb": round(extra, 1), "limit_s": limit_s,
            "ok": refused and wall - setup < limit_s and extra < LIMIT_MB,
            "message": (lines[-1] if lines else "")[:300]}


def run_all(only: str | None = None) -> dict:
    """Every case (those whose id holds ``only``, where given): the results document."""
    from amot_mj.locks import hold_run

    with tempfile.TemporaryDirectory(prefix="amot-mj-refusals-") as tmp:
        d = Path(tmp)
        make_files(d)
        load = [round(x, 2) for x in os.getloadavg()]  # before the cases: the machine's own
        base = baseline(d)
        rows = []
        with hold_run(d / "runs" / "held"):  # a training that writes there, for case 1
            for case in cases():
                if only is None or only in case[0]:
                    rows.append(run_case(case, d, base))
                    r = rows[-1]
                    print(f"{'ok  ' if r['ok'] else 'FAIL'} {r['wall_s'] - r['setup_s']:6.2f} s "
                          f"{r['above_start_mb']:6.1f} MB  {r['case']}", file=sys.stderr,
                          flush=True)
    import datetime

    return {"limits": {"wall_s": LIMIT_S, "above_start_mb": LIMIT_MB}, "baseline": base,
            "date": datetime.date.today().isoformat(), "load": load,
            "python": sys.version.split()[0], "cpus": os.cpu_count(), "cases": rows,
            "summary": summary(rows)}


def summary(rows: list[dict]) -> dict:
    """How many cases passed, which did not, and the extremes."""
    walls = [r["wall_s"] - r.get("setup_s", 0.0) for r in rows]  # the refusals' own
    mems = [r["above_start_mb"] for r in rows]
    return {"cases": len(rows), "ok": sum(r["ok"] for r in rows),
            "not_refused": [r["case"] for r in rows if not r["refused"]],
            "over_limits": [r["case"] for r in rows if r["refused"] and not r["ok"]],
            "wall_s_median": round(statistics.median(walls), 3) if walls else None,
            "wall_s_max": round(max(walls), 3) if walls else None, "above_start_mb_max": max(mems, default=None),
            "cpu_s_max": max((r["cpu_s"] for r in rows), default=None)}


def table(doc: dict) -> str:
    """The results as a Markdown table, slowest first, with the summary line."""
    own = lambda r: r["wall_s"] - r.get("setup_s", 0.0)  # noqa: E731 - the refusal's seconds
    rows = sorted(doc["cases"], key=lambda r: -own(r))
    out = ["| case | refused | wall s | setup s | CPU s | MB above start |",
           "|---|---|---|---|---|---|"]
    out += [f"| {r['case'].replace('|', '/')} | {'yes' if r['refused'] else 'NO'} | "
            f"{own(r):.2f} | {r.get('setup_s', 0.0):.2f} | {r['cpu_s']:.2f} | "
            f"{r['above_start_mb']:.0f} |" for r in rows]
    s = doc["summary"]
    out.append(f"\n{s['ok']}/{s['cases']} within {doc['limits']['wall_s']} s and "
               f"{doc['limits']['above_start_mb']:.0f} MB (median {s['wall_s_median']} s, "
               f"slowest {s['wall_s_max']} s, most {s['above_start_mb_max']} MB; a bare "
               f"interpreter {doc['baseline']['wall_s']:.2f} s, {doc['baseline']['rss_mb']:.0f} MB)")
    return "\n".join(out)




@dataclass
class Args:
    """Time every refusal of a hostile input in a fresh interpreter."""

    json: str | None = arg(None, "also write the results to this JSON file")
    only: str | None = arg(None, "only the cases whose name holds this text")


def main(argv=None) -> int:
    a = parse(Args, argv)
    from amot_mj.io import atomic_write_json

    doc = run_all(a.only)
    print(table(doc))
    if a.json:
        atomic_write_json(a.json, doc, indent=1)
        print(f"wrote {a.json}")
    return 0 if doc["summary"]["ok"] == doc["summary"]["cases"] else 1


if __name__ == "__main__":
    sys.exit(run_main(main))
