"""Property-based tests: every outcome is a valid result or the project's error, never another
exception. The config loader on random YAML; the action checks of the four environments on
random actions; the policy and recording loaders on mutated files (byte flips, truncations,
enlarged headers). The loaders get 2,000 examples each; the other loaders and the library's
entry points are in ``tests/test_loader_fuzz.py``."""

import io
import json
import shutil
import zipfile
from pathlib import Path

import numpy as np
import pytest
import yaml
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from amot_mj.config import Config, load_config
from amot_mj.errors import AmotError

ROOT = Path(__file__).resolve().parents[1]
FIELDS = [f for f in Config.__dataclass_fields__]
FAST = settings(max_examples=60, deadline=None,
                suppress_health_check=[HealthCheck.too_slow, HealthCheck.function_scoped_fixture])
# the loaders: 2,000 examples each (a loader fuzzed by two tests: 1,000 each), derived from a
# fixed seed so that every run tries the same files
LOADER = settings(max_examples=2000, deadline=None, derandomize=True, database=None,
                  suppress_health_check=[HealthCheck.too_slow, HealthCheck.function_scoped_fixture,
                                         HealthCheck.data_too_large])
HALF = settings(LOADER, max_examples=1000)
_SPOTS: dict = {}


def spot(factory, name: str) -> Path:
    """One folder per test for all its examples (a folder each would leave thousands)."""
    if name not in _SPOTS:
        _SPOTS[name] = factory.mktemp(name)
    return _SPOTS[name]

scalars = st.one_of(st.none(), st.booleans(), st.integers(-10 ** 12, 10 ** 12),
                    st.floats(allow_nan=True, allow_infinity=True), st.text(max_size=12))
values = st.recursive(scalars, lambda inner: st.one_of(st.lists(inner, max_size=5),
                                                       st.dictionaries(st.text(max_size=5),
                                                                       inner, max_size=3)),
                      max_leaves=12)


@HALF
@given(st.dictionaries(st.sampled_from(FIELDS + ["bogus"]), values, max_size=4))
def test_config_loader_on_random_yaml(tmp_path_factory, data):
    f = spot(tmp_path_factory, "cfg") / "c.yaml"
    f.write_text(yaml.safe_dump(data))
    try:
        cfg = load_config(f)
    except AmotError:
        return
    assert isinstance(cfg, Config) and cfg == Config(**{**cfg.__dict__})


@HALF
@given(st.binary(max_size=300))
def test_config_loader_on_random_bytes(tmp_path_factory, text):
    f = spot(tmp_path_factory, "cfg") / "c.yaml"
    f.write_bytes(text)
    try:
        load_config(f)
    except AmotError:
        pass


# ---- actions: accepted, or the project's error (an ArgumentTypeError or UsageError, which are
# also the TypeError / ValueError the action errors document) ----
action_values = st.one_of(
    st.integers(-3, 12), st.floats(allow_nan=True), st.booleans(), st.none(), st.text(max_size=3),
    st.sampled_from([np.int8(3), np.int64(4), np.uint8(2), np.float32(1.0), np.bool_(True)]),
)


def arrays(shape_options, dtypes=("int64", "int32", "int8", "uint8", "float64", "bool")):
    return st.tuples(st.sampled_from(shape_options), st.sampled_from(dtypes),
                     st.integers(-2, 10)).map(lambda t: np.full(t[0], t[2]).astype(t[1]))


def check_step(step, action):
    from amot_mj.errors import AmotError

    try:
        step(action)
    except AmotError:
        pass


@pytest.fixture(scope="module")
def envs():
    from amot_mj.envs import CoordinatorEnv, ExecutorEnv, MultiCameraEnv

    cfg = load_config("n4m5", episode_steps=10 ** 6)
    ex, co, mc = ExecutorEnv(cfg, 2), CoordinatorEnv(cfg), MultiCameraEnv(cfg)
    for e in (ex, co, mc):
        e.reset(seed=0)
    return ex, co, mc


@FAST
@given(st.one_of(action_values, arrays([(), (1,), (2,), (4,)])))
def test_executor_env_actions(envs, action):
    check_step(envs[0].step, action)


@FAST
@given(st.one_of(action_values, arrays([(20,), (4, 5), (19,), (21,)])))
def test_coordinator_env_actions(envs, action):
    check_step(envs[1].step, action)


@FAST
@given(st.one_of(action_values, st.dictionaries(st.sampled_from(["camera_0", "camera_1",
                                                                  "camera_2", "camera_3", "x"]),
                                                action_values, max_size=5)))
def test_multi_camera_env_actions(envs, action):
    check_step(envs[2].step, action)


@pytest.fixture(scope="module")
def batch():
    from amot_mj.envs.warp import BatchedMultiCameraEnv

    b = BatchedMultiCameraEnv(load_config("n4m5", episode_steps=10 ** 6), 2)
    b.reset(seed=0)
    return b


@settings(max_examples=25, deadline=None,
          suppress_health_check=[HealthCheck.too_slow, HealthCheck.function_scoped_fixture])
@given(st.one_of(action_values, arrays([(2, 4), (4,), (2, 3), (1, 4)],
                                       ("int64", "int32", "int16", "int8", "uint8", "float32",
                                        "bool"))))
def test_batched_env_actions(batch, action):
    check_step(batch.step, action)


# ---- loaders on mutated files ----
def mutate(data: bytes, draw) -> bytes:
    kind = draw(st.sampled_from(["flip", "truncate", "insert"]))
    if kind == "truncate":
        return data[:draw(st.integers(0, max(len(data) - 1, 0)))]
    i = draw(st.integers(0, len(data) - 1))
    if kind == "flip":
        return data[:i] + bytes([data[i] ^ draw(st.integers(1, 255))]) + data[i + 1:]
    return data[:i] + draw(st.binary(min_size=1, max_size=16)) + data[i:]


@pytest.fixture(scope="module")
def policy_files(tmp_path_factory):
    d = tmp_path_factory.mktemp("pol")
    for ext in (".pt", ".json"):
        shutil.copy(ROOT / "assets" / "policies" / "executors" / f"k1{ext}", d / f"k1{ext}")
    return d / "k1"


@LOADER
@given(st.data())
def test_policy_loader_on_mutated_files(policy_files, tmp_path_factory, data):
    from amot_mj.policies.io import PolicyLoadError, load_policy

    d = spot(tmp_path_factory, "mut")
    stem = d / "k1"
    which = data.draw(st.sampled_from([".pt", ".json", "header"]))
    pt, js = policy_files.with_suffix(".pt").read_bytes(), policy_files.with_suffix(".json").read_text()
    if which == ".pt":
        pt = mutate(pt, data.draw)
    elif which == ".json":
        js = mutate(js.encode(), data.draw).decode("latin-1")
    else:  # an enlarged description: a network, space or width far beyond any shipped one
        meta = json.loads(js)
        key = data.draw(st.sampled_from(["net_arch", "observation_space", "action_space"]))
        big = data.draw(st.integers(10 ** 4, 10 ** 12))
        meta[key] = {"net_arch": [big, big], "observation_space": {"type": "Box", "shape": [big],
                                                                   "low": [0], "high": [1]},
                     "action_space": {"type": "Discrete", "n": big}}[key]
        js = json.dumps(meta)
    stem.with_suffix(".pt").write_bytes(pt)
    stem.with_suffix(".json").write_text(js, encoding="latin-1")
    try:
        load_policy(stem)
    except PolicyLoadError:
        pass


@pytest.fixture(scope="module")
def recording_bytes(tmp_path_factory):
    from amot_mj.render.recording import record_rollout

    path = tmp_path_factory.mktemp("rec") / "r.npz"
    record_rollout(load_config("n4m5", episode_steps=3), "greedy", 1_000_000).save(path)
    return path.read_bytes()


def enlarge_header(data: bytes, draw) -> bytes:
    """A member's .npy header claiming a bigger shape than its data (the zip rewritten)."""
    src = zipfile.ZipFile(io.BytesIO(data))
    names = src.namelist()
    victim = draw(st.sampled_from(names))
    factor = draw(st.sampled_from([2, 1000, 10 ** 9]))
    out = io.BytesIO()
    with zipfile.ZipFile(out, "w", zipfile.ZIP_DEFLATED) as z:
        for n in names:
            b = src.read(n)
            if n == victim:
                arr = np.load(io.BytesIO(b), allow_pickle=False)
                head = io.BytesIO()
                shape = (arr.shape[0] * factor, *arr.shape[1:]) if arr.ndim else (factor,)
                np.lib.format.write_array_header_1_0(
                    head, {"descr": np.lib.format.dtype_to_descr(arr.dtype),
                           "fortran_order": False, "shape": shape})
                b = head.getvalue() + arr.tobytes()
            z.writestr(n, b)
    return out.getvalue()


@LOADER
@given(st.data())
def test_recording_loader_on_mutated_files(recording_bytes, tmp_path_factory, data):
    from amot_mj.render.recording import RecordingError, load_recording

    which = data.draw(st.sampled_from(["bytes", "header"]))
    blob = mutate(recording_bytes, data.draw) if which == "bytes" else \
        enlarge_header(recording_bytes, data.draw)
    path = spot(tmp_path_factory, "mutrec") / "r.npz"
    path.write_bytes(blob)
    try:
        rec = load_recording(path)
    except RecordingError:
        return
    assert rec.steps == 3
