"""torch's thread count: one for the small networks, unless the user chose (`amot_mj.threads`)."""

from __future__ import annotations

import json
import subprocess
import sys

import pytest
import torch

from amot_mj import threads
from amot_mj.commands import main


@pytest.fixture
def fresh(monkeypatch):
    """This process as if no thread count were set yet; torch's count restored afterwards."""
    before = torch.get_num_threads()
    monkeypatch.setattr(threads, "_done", False)
    monkeypatch.delenv(threads.ENV, raising=False)
    yield monkeypatch
    torch.set_num_threads(before)


def test_commands_run_torch_on_one_thread_unless_the_user_chose(fresh):
    torch.set_num_threads(2)
    assert threads.for_commands() == 1 and torch.get_num_threads() == 1
    assert threads.configured()
    fresh.setenv(threads.ENV, "2")
    assert threads.for_commands() == 2 and torch.get_num_threads() == 2
    assert threads.for_commands(3) == 3 and torch.get_num_threads() == 3  # --threads wins
    fresh.setenv(threads.ENV, "many")  # malformed: torch ignores it, and so do we
    assert threads.chosen() is None


def test_make_policy_sets_one_thread_once(fresh):
    from amot_mj.envs import MultiCameraEnv
    from amot_mj.policies import make_policy

    torch.set_num_threads(2)
    make_policy("greedy", MultiCameraEnv("n4m5"))
    assert torch.get_num_threads() == 1
    torch.set_num_threads(2)  # the user's own choice afterwards stands
    make_policy("greedy", MultiCameraEnv("n4m5"))
    assert torch.get_num_threads() == 2


def test_make_policy_keeps_the_users_omp_num_threads(fresh):
    from amot_mj.envs import MultiCameraEnv
    from amot_mj.policies import make_policy

    fresh.setenv(threads.ENV, "2")
    torch.set_num_threads(2)
    make_policy("greedy", MultiCameraEnv("n4m5"))
    assert torch.get_num_threads() == 2


@pytest.mark.parametrize("argv", [["--threads", "0", "evaluate"], ["--threads=x", "evaluate"],
                                  ["--threads"]])
def test_a_bad_threads_option_is_refused(argv, capsys):
    assert main(argv) == 2
    err = capsys.readouterr().err
    assert "--threads" in err and "1..1024" in err


def test_threads_reaches_the_subcommand():
    code = ("import torch, sys; from amot_mj.commands import main; "
            "main(['--threads', '2', 'bench', '--help']); "
            "sys.stderr.write('threads=%d' % torch.get_num_threads())")
    res = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                         env={"PATH": "/usr/bin:/bin", "MUJOCO_GL": "egl"}, check=False)
    assert "threads=2" in res.stderr, res.stderr[-1000:]


@pytest.mark.slow
def test_bench_eval_times_every_setting(tmp_path):
    res = subprocess.run([sys.executable, "-m", "amot_mj.commands", "bench", "--eval",
                          "--eval-methods", "greedy", "--eval-episodes", "1", "--eval-rounds",
                          "1", "--json"], capture_output=True, text=True, check=False)
    assert res.returncode == 0, res.stderr[-2000:]
    out = json.loads(res.stdout)
    rows = out["results"]["greedy"]
    assert set(rows) == {f"torch default ({out['cores']} threads)", "amot-mj default",
                         "one thread"}
    assert rows["one thread"]["over_one_thread"] == 1.0
    assert all(r["wall_s"] > 0 for r in rows.values())
