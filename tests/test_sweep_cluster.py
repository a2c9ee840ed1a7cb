"""Sweeps on a multi-node Ray cluster on this machine (a head and two worker nodes) with no
shared run folder: storage is a third folder given as a URI, every training works in its own
scratch folder, the code reaches the workers through runtime_env, and a worker node killed
mid-training costs nothing but the steps since its last uploaded checkpoint."""

import json
import os
import re
import subprocess
import sys
import time
from pathlib import Path

import pytest

pytestmark = pytest.mark.slow
ROOT = Path(__file__).resolve().parents[1]
SMOKE = ROOT / "sweeps" / "smoke.yaml"


@pytest.fixture
def cluster(monkeypatch):
    pytest.importorskip("ray")
    from ray.cluster_utils import Cluster

    # the nodes import the code from the runtime_env only, never from this checkout's path
    monkeypatch.delenv("PYTHONPATH", raising=False)
    monkeypatch.setenv("MUJOCO_GL", "egl")
    c = Cluster(initialize_head=True, head_node_args={"num_cpus": 0})
    workers = [add_node(c) for _ in range(2)]
    c.wait_for_nodes()
    yield c, workers
    c.shutdown()


def add_node(c):
    """A one-CPU worker node with its own runtime_env folder, as a separate machine has: the
    simulated nodes share one session folder, and a node killed while it unpacks or drops the
    code package must not take the package from under another node's training."""
    add_node.count = getattr(add_node, "count", 0) + 1
    return c.add_node(num_cpus=1, runtime_env_dir_name=f"runtime_resources_{add_node.count}")


def driver(address, *args, cwd, timeout=1500):
    """The sweep command as a user runs it, from ``cwd``, joining the cluster at ``address``."""
    env = {**os.environ, "PYTHONPATH": str(ROOT), "MUJOCO_GL": "egl"}
    return subprocess.Popen([sys.executable, "-m", "amot_mj.commands", "sweep", *map(str, args),
                             "--address", address], cwd=cwd, env=env, text=True,
                            stdout=subprocess.PIPE, stderr=subprocess.STDOUT)


def finish(proc, timeout=1500):
    out, _ = proc.communicate(timeout=timeout)
    return proc.returncode, out


def probe(address, runs):
    """Where a task of the sweep's runtime_env runs: its working directory and its code."""
    import ray

    from amot_mj.cluster import runtime_env

    ray.init(address=address, runtime_env=runtime_env(runs), log_to_driver=False)

    @ray.remote(num_cpus=1)
    def where():
        import amot_mj

        return os.getcwd(), amot_mj.__file__

    try:
        return ray.get(where.remote())
    finally:
        ray.shutdown()


def listing(folder: Path) -> set:
    return {p.relative_to(folder).as_posix() for p in folder.rglob("*")
            if "__pycache__" not in p.parts}


def test_smoke_sweep_on_a_cluster_with_storage(cluster, tmp_path):
    from amot_mj.cluster import Runs
    from amot_mj.sweep import job_state, load_sweep, plan, read_choice, search_jobs

    c, _ = cluster
    work, store, scratch, res = (tmp_path / n for n in ("driver", "store", "scratch", "res"))
    work.mkdir()
    runs = Runs.at(storage=store, scratch=scratch)
    cwd, code = probe(c.address, runs)
    assert not code.startswith(str(ROOT)) and code.startswith(cwd)  # the runtime_env's copy
    before = listing(Path(cwd))
    git = ["git", "status", "--porcelain", "--untracked-files=all"]
    repo = subprocess.run(git, cwd=ROOT, capture_output=True, text=True).stdout
    t0 = time.perf_counter()
    # a relative --storage means the folder beside the driver's directory, on every node
    rc, out = finish(driver(c.address, SMOKE, "--storage", "../store", "--scratch", scratch,
                            "--upload-every", "1", "--results", res, cwd=work))
    print(f"smoke sweep on a 3-node cluster: {time.perf_counter() - t0:.0f} s")
    assert rc == 0, out
    assert "trainings" in out and "storage file://" in out
    spec = load_sweep(SMOKE)
    choice = read_choice(spec, res)
    jobs = search_jobs(spec, Path(".")) + plan(spec, Path("."), choice)
    assert all(job_state(j, runs) == "done" for j in jobs)
    # the layout of a local runs/ folder, in the storage
    assert (store / "smoke" / "seed1" / "coordinator_n6m5" / "summary.json").is_file()
    assert (store / "smoke" / "search" / "executors" / "k2" / "summary.json").is_file()
    coord = json.loads((store / "smoke" / "seed0" / "coordinator_n4m5" / "config.json")
                       .read_text())
    assert coord["executors"] == "../executors"  # portable: no scratch path is stored
    for f in ("table1.md", "table1.json", "fig5.png", "shipped_seeds.json", "manifest.json",
              "marl_eval.json", "protocol.json"):
        assert (res / f).is_file(), f
    assert (res / "progress" / "seed1" / "coordinator_n6m5" / "progress.csv").is_file()
    assert (res / "test" / "hrl_n4m5_seed0.json").is_file()
    # no task wrote outside its scratch folder and the storage
    assert list(work.iterdir()) == []  # the driver's working directory holds no run folder
    assert not scratch.exists() or list(scratch.iterdir()) == []  # every scratch folder removed
    assert listing(Path(cwd)) == before  # the tasks' working directory is as it came
    assert subprocess.run(git, cwd=ROOT, capture_output=True, text=True).stdout == repo
    # a second run retrains nothing and rewrites no stored file
    stamps = {p: p.stat().st_mtime_ns for p in store.rglob("*") if p.is_file()}
    rc, out = finish(driver(c.address, SMOKE, "--storage", store, "--scratch", scratch,
                            "--results", res, "--no-report", cwd=work))
    assert rc == 0, out
    assert "0 to resume, 0 new" in out
    assert stamps == {p: p.stat().st_mtime_ns for p in store.rglob("*") if p.is_file()}


KILLED = """name: killed
presets: [n4m5]
seeds: [0]
executors:
  k: [1]
  total_steps: 4000
  args: {n_envs: 1, net_arch: [8], episode_steps: 40, eval_episodes: 1, eval_every: 100000,
         checkpoint_every: 400, targets: coverable}
methods:
  hrl: {total_steps: 32, args: {n_envs: 1, n_steps: 32, batch_size: 32, checkpoint_every: 32}}
"""


def test_a_killed_node_costs_only_the_steps_since_the_uploaded_checkpoint(cluster, tmp_path):
    c, workers = cluster
    (tmp_path / "killed.yaml").write_text(KILLED)
    store, work = tmp_path / "store", tmp_path / "driver"
    work.mkdir()
    run = store / "killed" / "seed0" / "executors" / "k1"
    log = store / "killed" / "seed0" / "executors" / "logs" / "k1.log"
    proc = driver(c.address, tmp_path / "killed.yaml", "--storage", store, "--scratch",
                  tmp_path / "scratch", "--upload-every", "1", "--no-report", "--results",
                  tmp_path / "res", cwd=work)
    deadline = time.time() + 900
    while not (run / "checkpoints" / "latest.json").is_file() or not log.is_file():
        assert proc.poll() is None and time.time() < deadline, proc.communicate()[0]
        time.sleep(0.2)
    assert not (run / "summary.json").is_file()
    stored = json.loads((run / "checkpoints" / "latest.json").read_text())["num_timesteps"]
    node = re.search(r"attempt on node (\w+)", log.read_text()).group(1)
    victim = next(w for w in workers if w.node_id.startswith(node))
    c.remove_node(victim, allow_graceful=False)  # the node dies mid-training
    add_node(c)
    rc, out = finish(proc)
    assert rc == 0, out
    text = log.read_text()
    attempts = re.findall(r"\[sweep\] attempt on node \w+: (.*)", text)
    assert len(attempts) == 2 and attempts[0] == "new run", text
    resumed = int(re.search(r"from the stored checkpoint (\d+)", attempts[1]).group(1))
    assert 400 <= stored <= resumed < 4000  # from its upload, not from 0
    summary = json.loads((run / "summary.json").read_text())
    assert summary["num_timesteps"] >= 4000
    rows = (run / "progress.csv").read_text().splitlines()
    assert rows[0].startswith("env_steps") and rows.count(rows[0]) == 1
    steps = [int(r.split(",")[0]) for r in rows[1:]]
    # one row per 40-step episode, in order: no gap and no duplicate across the resume
    # one row per 40-step episode; at the resume point the episode in progress is lost (no
    # trainer saves mid-episode state), so one step between rows may be up to two episodes
    gaps = [b - a for a, b in zip([0] + steps, steps, strict=False)]
    assert all(0 < g <= 80 for g in gaps) and sum(g != 40 for g in gaps) <= 1, steps
    assert len(set(rows)) == len(rows)
    assert steps[-1] >= 4000 - 40
    assert (store / "killed" / "seed0" / "coordinator_n4m5" / "summary.json").is_file()


def test_relative_runs_from_another_directory(tmp_path):
    """A relative --runs is the caller's folder, for the driver and for every task."""
    (tmp_path / "m.yaml").write_text(
        "name: rel\npresets: [n4m5]\nseeds: [0]\nmethods:\n  mappo: {total_steps: 64, args: "
        "{n_envs: 1, hidden: 8, checkpoint_every: 64, eval_every: 64, eval_episodes: 1}}\n")
    elsewhere = tmp_path / "elsewhere"
    elsewhere.mkdir()
    env = {**os.environ, "PYTHONPATH": str(ROOT), "MUJOCO_GL": "egl"}
    for _ in range(2):  # the second run finds the first one's folder
        out = subprocess.run([sys.executable, "-m", "amot_mj.commands", "sweep",
                              str(tmp_path / "m.yaml"), "--runs", "rr", "--results", "res",
                              "--no-report", "--max-parallel", "1"], cwd=elsewhere, env=env,
                             capture_output=True, text=True, timeout=600)
        assert out.returncode == 0, out.stdout + out.stderr
    assert "1 done, 0 to resume, 0 new" in out.stdout
    assert (elsewhere / "rr" / "rel" / "seed0" / "mappo_n4m5" / "summary.json").is_file()
    assert not (ROOT / "rr").exists() and not (ROOT / "runs" / "rel").exists()


def test_a_user_error_is_not_retried_and_its_log_tail_is_shown(tmp_path):
    """A training that stops on a user error (an AmotError raised by its trainer in its task's
    process) runs once; the sweep shows its log's tail and stops with one line naming the
    training. A value its settings refuse is refused before Ray starts."""
    env = {**os.environ, "PYTHONPATH": str(ROOT), "MUJOCO_GL": "egl"}

    def sweep(args: str):
        (tmp_path / "m.yaml").write_text(
            "name: bad\npresets: [n4m5-occ]\nseeds: [0]\nmethods:\n  mappo: {total_steps: 64, "
            f"args: {{{args}}}}}\n")
        return subprocess.run([sys.executable, "-m", "amot_mj.commands", "sweep",
                               str(tmp_path / "m.yaml"), "--storage", tmp_path / "store",
                               "--results", tmp_path / "res", "--no-report", "--max-parallel",
                               "1"], cwd=tmp_path, env=env, capture_output=True, text=True,
                              timeout=600)

    out = sweep("n_envs: 1, workers: 3")  # the settings' own check: before anything runs
    assert out.returncode == 2, out.stdout + out.stderr
    assert out.stderr.strip() == "error: sweep training seed0/mappo_n4m5-occ: --workers 3 must " \
                                 "be in 0..--n-envs (1)"
    assert not (tmp_path / "store").exists()
    out = sweep("n_envs: 1, backend: warp")  # the trainer's: it needs the preset's config
    assert out.returncode == 2, out.stdout + out.stderr
    err = [x for x in out.stderr.splitlines() if x.startswith("error:")]  # Ray may warn too
    assert len(err) == 1 and "seed0/mappo_n4m5-occ" in err[0] and "not retried" in err[0], err
    assert "--backend warp does not model occluders" in err[0]
    assert "| error: --backend warp does not model occluders" in out.stdout  # its log's tail
    log = (tmp_path / "store" / "bad" / "seed0" / "logs" / "mappo_n4m5-occ.log").read_text()
    assert log.count("[sweep] attempt") == 1
