"""Every environment reproduces its reference trajectory (tests/trajectories.py wrote them at the
commit the World was built from): positions, actions, observations, coverage, rewards and every
numeric info, on every preset.

Every array is compared exactly, but the float64 ones (rewards, metrics and reconstruction errors:
means and sums over cameras and targets, least-squares triangulation) to a relative `RTOL`: NumPy's
reductions and LAPACK take other SIMD paths on other CPUs (with AVX-512 or without), which moves
their last bits (by up to about 1,000 units in the last place for the triangulation's solve). Positions, actions, observations (float32) and coverage stay exact, and the same machine
reproduces every array bit for bit (tests/test_envs.py, tests/test_world.py)."""

from __future__ import annotations

import numpy as np
import pytest
import trajectories

RTOL, ATOL = 1e-9, 1e-12  # float64 results: their last bits depend on the CPU's SIMD width


def same(got: np.ndarray, want: np.ndarray) -> bool:
    """Equal arrays: exactly, or float64 ones within `RTOL` and `ATOL` (NaN where the other has
    NaN)."""
    if got.shape != want.shape or got.dtype != want.dtype:
        return False
    if want.dtype != np.float64:
        return np.array_equal(got, want, equal_nan=want.dtype.kind == "f")
    nan = np.isnan(want)
    if not np.array_equal(nan, np.isnan(got)):
        return False
    g, w = got[~nan], want[~nan]
    return bool(np.allclose(g, w, rtol=RTOL, atol=ATOL))


def test_same_tells_a_bit_flip_in_float32_and_a_real_change_in_float64():
    a = np.array([0.1, 0.7, np.nan])
    assert same(a, a.copy()) and same(a + np.spacing(a) * 900, a)
    assert not same(a + 1e-6, a) and not same(a.astype(np.float32) + np.float32(1e-7),
                                              a.astype(np.float32))


@pytest.mark.parametrize("preset", trajectories.PRESETS)
def test_every_env_reproduces_its_reference_trajectory(preset):
    with np.load(trajectories.DATA / f"{preset}.npz", allow_pickle=False) as f:
        want = {k: f[k] for k in f.files}
    got = trajectories.record(preset)
    assert sorted(got) == sorted(want)
    differ = [k for k in want if not same(got[k], want[k])]
    assert not differ, f"{len(differ)} of {len(want)} arrays differ: {differ[:10]}"
