"""Hypothesis on every loader and on the library's entry points, 2,000 examples each: whatever
it is given, a loader returns its value or raises an `amot_mj.errors.AmotError`; any other
exception fails the test. The examples are derived from a fixed seed (``derandomize``), so a
run is the same everywhere; the files are small, so each example takes milliseconds.

Covered here: sweep files (`load_sweep`), configs as JSON (`from_json`), JSON files
(`read_json`), checkpoint records (`read_latest`), torch weights (`load_weights`, and the
torch-free `amot_mj.weights.read_state_arrays`), SB3 checkpoints (`safe_sb3_load`), MARL policy
folders (`make_policy` with a path), the hierarchy's policy folders (a specialist's and the
generalist's ``coordinator.json``, ``config.json`` and ``coordinator.pt``, each example
loading eight networks), run-folder lock and storage lease records (`amot_mj.locks`,
`amot_mj.storage.lease`), ``--set key=value`` pairs (`amot_mj.cli.parse_set_pairs`, then
`load_config`), and `make_policy`, the env constructors and `load_config` with arguments of any
type. Config files, SB3 policy files and recordings are fuzzed in
``tests/test_reliability_fuzz.py`` with the same settings."""

from __future__ import annotations

import io
import json
import shutil
import zipfile
from pathlib import Path

import pytest
import yaml
from hypothesis import HealthCheck, example, given, settings
from hypothesis import strategies as st

from amot_mj.errors import AmotError

ROOT = Path(__file__).resolve().parents[1]
LOADER = settings(max_examples=2000, deadline=None, derandomize=True, database=None,
                  suppress_health_check=[HealthCheck.too_slow,
                                         HealthCheck.function_scoped_fixture,
                                         HealthCheck.data_too_large])

scalars = st.one_of(st.none(), st.booleans(), st.integers(-10 ** 12, 10 ** 12),
                    st.floats(allow_nan=True, allow_infinity=True), st.text(max_size=10))
values = st.recursive(scalars, lambda inner: st.one_of(
    st.lists(inner, max_size=4), st.dictionaries(st.text(max_size=6), inner, max_size=3)),
    max_leaves=10)


def mutate(data: bytes, draw) -> bytes:
    """A byte flip, a truncation or an insertion somewhere in ``data``."""
    kind = draw(st.sampled_from(["flip", "truncate", "insert"]))
    if kind == "truncate" or not data:
        return data[:draw(st.integers(0, max(len(data) - 1, 0)))]
    i = draw(st.integers(0, len(data) - 1))
    if kind == "flip":
        return data[:i] + bytes([data[i] ^ draw(st.integers(1, 255))]) + data[i + 1:]
    return data[:i] + draw(st.binary(min_size=1, max_size=16)) + data[i:]


def only_amot_errors(call):
    try:
        return call()
    except AmotError:
        return None


@pytest.fixture(scope="module")
def place(tmp_path_factory):
    return tmp_path_factory.mktemp("fuzz")


# ---- sweep files ----
SWEEP_KEYS = ["name", "presets", "seeds", "executors", "methods", "validation", "search",
              "evaluate", "set", "runs_dir", "bogus"]
SMOKE = yaml.safe_load((ROOT / "sweeps" / "smoke.yaml").read_text())


@LOADER
@given(st.data())
def test_sweep_loader(place, data):
    from amot_mj.sweep import SweepSpec, load_sweep

    how = data.draw(st.sampled_from(["random", "edit", "bytes"]))
    f = place / "s.yaml"
    if how == "random":
        f.write_text(yaml.safe_dump(data.draw(st.dictionaries(st.sampled_from(SWEEP_KEYS),
                                                               values, max_size=5))))
    elif how == "edit":  # the smoke sweep with one key replaced or removed
        d = json.loads(json.dumps(SMOKE))
        key = data.draw(st.sampled_from(sorted(d) + ["bogus"]))
        if data.draw(st.booleans()):
            d[key] = data.draw(values)
        else:
            d.pop(key, None)
        f.write_text(yaml.safe_dump(d))
    else:
        f.write_bytes(mutate((ROOT / "sweeps" / "smoke.yaml").read_bytes(), data.draw))
    spec = only_amot_errors(lambda: load_sweep(f))
    assert spec is None or isinstance(spec, SweepSpec)


# ---- JSON: configs, any file, checkpoint records ----
CONFIG_JSON = None


@LOADER
@given(st.data())
def test_config_from_json(data):
    from amot_mj.config import Config, from_json, load_config

    global CONFIG_JSON
    CONFIG_JSON = CONFIG_JSON or load_config("n4m5").to_json()
    how = data.draw(st.sampled_from(["edit", "bytes"]))
    if how == "edit":
        d = json.loads(CONFIG_JSON)
        key = data.draw(st.sampled_from(sorted(d) + ["bogus"]))
        d[key] = data.draw(values)
        text = json.dumps(d)
    else:
        text = mutate(CONFIG_JSON.encode(), data.draw).decode("latin-1")
    cfg = only_amot_errors(lambda: from_json(text))
    assert cfg is None or isinstance(cfg, Config)


@LOADER
@given(st.one_of(st.binary(max_size=200), values.map(lambda v: json.dumps(v).encode())))
def test_read_json_and_checkpoint_records(place, blob):
    from amot_mj.io import read_json
    from amot_mj.runtime.run_folders import read_latest

    (place / "checkpoints").mkdir(exist_ok=True)
    f = place / "checkpoints" / "latest.json"
    f.write_bytes(blob)
    only_amot_errors(lambda: read_json(f, "file", ("num_timesteps",)))
    rec = only_amot_errors(lambda: read_latest(place))
    assert rec is None or rec["num_timesteps"] >= 0


# ---- weights: torch files, SB3 checkpoints, MARL policy folders ----
@pytest.fixture(scope="module")
def weights_bytes():
    return (ROOT / "assets" / "policies" / "executors" / "k1.pt").read_bytes()


@LOADER
@given(st.data())
def test_weights_readers_on_mutated_files(place, weights_bytes, data):
    from amot_mj.io import load_weights
    from amot_mj.weights import read_state_arrays

    f = place / "w.pt"
    f.write_bytes(mutate(weights_bytes, data.draw))
    arrays = only_amot_errors(lambda: read_state_arrays(f))
    state = only_amot_errors(lambda: load_weights(f))
    assert arrays is None or isinstance(arrays, dict)
    assert state is None or isinstance(state, dict)


@pytest.fixture(scope="module")
def sb3_checkpoint(tmp_path_factory):
    from stable_baselines3 import PPO

    from amot_mj.config import load_config
    from amot_mj.envs import ExecutorEnv

    d = tmp_path_factory.mktemp("sb3")
    env = ExecutorEnv(load_config("n4m5"), k=1)
    PPO("MlpPolicy", env, n_steps=64, batch_size=64, seed=0, device="cpu",
        policy_kwargs={"net_arch": [8]}).save(d / "ckpt.zip")
    return (d / "ckpt.zip").read_bytes(), env


def rezip(blob: bytes, draw) -> bytes:
    """The zip with one member mutated (its data JSON edited, or its bytes changed)."""
    src = zipfile.ZipFile(io.BytesIO(blob))
    names = src.namelist()
    victim = draw(st.sampled_from(names))
    out = io.BytesIO()
    with zipfile.ZipFile(out, "w", zipfile.ZIP_DEFLATED) as z:
        for n in names:
            b = src.read(n)
            if n == victim:
                if n == "data" and draw(st.booleans()):
                    d = json.loads(b)
                    d[draw(st.sampled_from(sorted(d) + ["bogus"]))] = draw(values)
                    b = json.dumps(d).encode()
                else:
                    b = mutate(b, draw)
            z.writestr(n, b)
    return out.getvalue()


@LOADER
@given(st.data())
def test_sb3_checkpoint_loader(place, sb3_checkpoint, data):
    from stable_baselines3 import PPO

    from amot_mj.policies.sb3_checkpoints import safe_sb3_load

    blob, env = sb3_checkpoint
    f = place / "ckpt.zip"
    f.write_bytes(mutate(blob, data.draw) if data.draw(st.booleans()) else rezip(blob, data.draw))
    only_amot_errors(lambda: safe_sb3_load(PPO, f, env, {"lr_schedule": 3e-4, "clip_range": 0.2},
                                           {"policy_kwargs": {"net_arch": [8]}}))


@pytest.fixture(scope="module")
def team_env():
    from amot_mj.envs import MultiCameraEnv

    return MultiCameraEnv("n4m5")


@LOADER
@given(st.data())
def test_marl_policy_folder(place, team_env, data):
    from amot_mj.policies import make_policy

    src = ROOT / "assets" / "policies" / "mappo" / "n4m5"
    d = place / "mappo"
    if d.exists():
        shutil.rmtree(d)
    shutil.copytree(src, d)
    desc, pt = next(d.glob("*.json")), next(d.glob("*.pt"))
    how = data.draw(st.sampled_from(["json", "edit", "pt"]))
    if how == "json":
        desc.write_bytes(mutate(desc.read_bytes(), data.draw))
    elif how == "edit":
        meta = json.loads(desc.read_text())
        meta[data.draw(st.sampled_from(sorted(meta) + ["bogus"]))] = data.draw(values)
        desc.write_text(json.dumps(meta))
    else:
        pt.write_bytes(mutate(pt.read_bytes(), data.draw))
    policy = only_amot_errors(lambda: make_policy(
        data.draw(st.sampled_from(["mappo", "maddpg", "mappo_bc"])), team_env, path=d))
    assert policy is None or policy.env is team_env


# ---- the library's entry points with arguments of any type ----
anything = st.one_of(values, st.binary(max_size=8), st.sampled_from(
    ["n4m5", "n6m6-occ", "greedy", "hrl", "/nonexistent/x.yaml", Path("n4m5"), "", "x" * 300]))


@LOADER
@given(anything, st.dictionaries(st.sampled_from(["bogus", "k", "path", "k_max"]),
                                 anything, max_size=2))
@example("hrl", {"path": "x" * 300})  # found by this test: a path too long to look up
@example("mappo", {"path": "a\0b"})
def test_make_policy_with_any_arguments(team_env, name, options):
    from amot_mj.policies import make_policy

    only_amot_errors(lambda: make_policy(name, team_env, **options))
    only_amot_errors(lambda: make_policy("greedy", name))


@LOADER
@given(anything, anything)
@example("x" * 300, b"")  # found by this test: a name too long to look up, a NUL, k=b''
@example("\0", 1)
def test_env_constructors_and_load_config_with_any_arguments(cfg, other):
    from amot_mj.config import load_config
    from amot_mj.envs import CoordinatorEnv, ExecutorEnv, MultiCameraEnv

    only_amot_errors(lambda: load_config(cfg))
    only_amot_errors(lambda: load_config("n4m5", **{"episode_steps": other}))
    if not isinstance(cfg, (str, Path)):  # a preset would build an env: slow, and tested apart
        only_amot_errors(lambda: MultiCameraEnv(cfg))
        only_amot_errors(lambda: ExecutorEnv(cfg, other))
        only_amot_errors(lambda: CoordinatorEnv(cfg))


# ---- lock and lease records ----
# The records are shallow by construction (`values` nests a few levels): a JSON record nested
# beyond 64 levels is left to `amot_mj.io.read_json`'s depth limit, which the lock and lease
# readers are moving to.
def _holder_records():
    import os
    import socket
    import time

    now = time.time()  # once: a beat this recent with a timeout of 10^9 s stays live all run
    fields = st.sampled_from(["host", "pid", "started", "started_unix", "command", "token",
                              "group", "timeout_s", "beat_unix", "beat", "bogus"])
    special = st.sampled_from([socket.gethostname(), "elsewhere", os.getpid(), 1, 0, -1,
                               2 ** 31, 10 ** 12, now, now - 10 ** 6, float("nan"),
                               float("inf"), 1e9, ""])
    return st.dictionaries(fields, st.one_of(special, values), max_size=8)


HOLDER_RECORDS = _holder_records()


def record_bytes(draw) -> bytes:
    how = draw(st.sampled_from(["record", "mutated", "bytes", "json"]))
    if how == "bytes":
        return draw(st.binary(max_size=200))
    if how == "json":
        return json.dumps(draw(values)).encode()
    rec = json.dumps(draw(HOLDER_RECORDS)).encode()
    return mutate(rec, draw) if how == "mutated" else rec


@LOADER
@given(st.data())
def test_lock_records(place, data):
    from amot_mj import locks

    run = place / "locked"
    run.mkdir(exist_ok=True)
    (run / locks.LOCK_FILE).write_bytes(record_bytes(data.draw))
    rec = only_amot_errors(lambda: locks.lock_holder(run))
    assert rec is None or isinstance(rec, dict)
    assert isinstance(locks.describe_holder(rec), str)
    try:
        only_amot_errors(lambda: locks.acquire(run, "fuzz", log=lambda line: None))
    finally:
        locks.release(run)


@LOADER
@given(st.data())
def test_lease_records(place, data):
    from amot_mj.storage import RunStore
    from amot_mj.storage.lease import Lease

    store = RunStore(place / "store")
    lease = Lease(store, "run/.lease.json", "run folder run", log=lambda line: None)
    store.write_bytes("run/.lease.json", record_bytes(data.draw))
    rec = only_amot_errors(lease.read)
    assert rec is None or isinstance(rec, dict)
    try:
        only_amot_errors(lease.acquire)
        if lease.held:
            only_amot_errors(lease.renew)
    finally:
        only_amot_errors(lease.release)


@pytest.mark.parametrize("reader", ["lock", "lease"])
def test_a_record_of_this_host_with_a_huge_pid(place, reader):
    """A record naming this host and a pid beyond 2^31 (no process has one) is a dead holder's,
    not Python's OverflowError from os.kill (the fuzz tests above did not reach it in 2000
    examples)."""
    import socket

    from amot_mj import locks
    from amot_mj.storage import RunStore
    from amot_mj.storage.lease import Lease

    rec = json.dumps({"host": socket.gethostname(), "pid": 10 ** 12, "beat_unix": 1.0,
                      "timeout_s": 5}).encode()
    if reader == "lock":
        run = place / "huge_pid"
        run.mkdir(exist_ok=True)
        (run / locks.LOCK_FILE).write_bytes(rec)
        try:
            only_amot_errors(lambda: locks.acquire(run, "fuzz", log=lambda line: None))
        finally:
            locks.release(run)
    else:
        store = RunStore(place / "store_huge_pid")
        store.write_bytes("run/.lease.json", rec)
        lease = Lease(store, "run/.lease.json", "run folder run", log=lambda line: None)
        try:
            only_amot_errors(lease.acquire)
        finally:
            only_amot_errors(lease.release)


# ---- hierarchy policy folders: a specialist's and the generalist's ----
@pytest.fixture(scope="module")
def hrl_root(tmp_path_factory):
    """Copies of a shipped specialist and the generalist, beside the executors their
    ``config.json`` names (``../../executors_table1/seed0``)."""
    root = tmp_path_factory.mktemp("hrl")
    src = ROOT / "assets" / "policies"
    shutil.copytree(src / "executors_table1" / "seed0", root / "executors_table1" / "seed0")
    return root


# each example loads a coordinator and seven executors: 2000 took 216 s on a loaded 2-core machine
@settings(LOADER)
@given(st.data())
def test_hrl_policy_folder(hrl_root, team_env, data):
    from amot_mj.policies import make_policy

    kind = data.draw(st.sampled_from(["hrl/n4m5", "hrl_generalist/dev"]))
    d = hrl_root / "fuzzed" / "policy"
    if d.exists():
        shutil.rmtree(d)
    shutil.copytree(ROOT / "assets" / "policies" / kind, d)
    victim = d / data.draw(st.sampled_from(["coordinator.json", "config.json", "coordinator.pt"]))
    how = data.draw(st.sampled_from(["mutate", "edit", "delete"]))
    if how == "delete":
        victim.unlink()
    elif how == "edit" and victim.suffix == ".json":
        meta = json.loads(victim.read_text())
        meta[data.draw(st.sampled_from(sorted(meta) + ["bogus"]))] = data.draw(values)
        victim.write_text(json.dumps(meta))
    else:
        victim.write_bytes(mutate(victim.read_bytes(), data.draw))
    name = data.draw(st.sampled_from(["hrl", "hrl_generalist"]))
    only_amot_errors(lambda: make_policy(name, team_env, path=d))


# ---- --set key=value ----
SET_KEYS = ["episode_steps", "mounts", "occluders", "layout", "n_targets", "fovx_deg",
            "detector", "camera_failures", "name", "bogus", ""]


@LOADER
@given(st.lists(st.one_of(
    st.text(max_size=30),
    st.tuples(st.sampled_from(SET_KEYS), st.one_of(
        st.text(max_size=30), values.map(lambda v: yaml.safe_dump(v, default_flow_style=True)
                                         .strip()))).map("=".join)), max_size=3))
@example(["mounts=*a"])
@example(["episode_steps=1e999"])
def test_set_values(items):
    from amot_mj.cli import parse_set_pairs
    from amot_mj.config import load_config

    pairs = only_amot_errors(lambda: parse_set_pairs(items))
    assert pairs is None or isinstance(pairs, dict)
    if pairs:
        only_amot_errors(lambda: load_config("n4m5", **pairs))
