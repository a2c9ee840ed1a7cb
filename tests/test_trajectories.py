"""Every environment reproduces its reference trajectory exactly (tests/trajectories.py wrote
them at the commit the World was built from): positions, actions, observations, coverage, rewards
and every numeric info, on every preset."""

from __future__ import annotations

import numpy as np
import pytest
import trajectories


@pytest.mark.parametrize("preset", trajectories.PRESETS)
def test_every_env_reproduces_its_reference_trajectory(preset):
    with np.load(trajectories.DATA / f"{preset}.npz", allow_pickle=False) as f:
        want = {k: f[k] for k in f.files}
    got = trajectories.record(preset)
    assert sorted(got) == sorted(want)
    differ = [k for k in want if got[k].shape != want[k].shape or got[k].dtype != want[k].dtype
              or not np.array_equal(got[k], want[k], equal_nan=want[k].dtype.kind == "f")]
    assert not differ, f"{len(differ)} of {len(want)} arrays differ: {differ[:10]}"
