"""Replay a recording in `dm_control.mujoco.Physics`, with no viewer and no code of the run.

```python
replay = Replay.from_file("rollout.npz")
physics = replay.seek(120)                       # state after control step 120
physics.named.data.cam_xpos["rig0/cam0"]         # named access
replay.joint_angles(120)["rig0/cam0"]            # (pan, tilt) in radians
replay.check()                                   # recompute coverage and metrics, compare
```
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from amot_mj._gl import import_dm_control
from amot_mj.config import from_json
from amot_mj.errors import UsageError
from amot_mj.render.recording import METRIC_KEYS, Recording, RecordingError, load_recording
from amot_mj.sim.core import observe_state
from amot_mj.sim.host import line_of_sight

dm_mujoco = import_dm_control("mujoco")

METRIC_ATOL = 1e-12  # a recorded metric matches its replay within this


class StepOutOfRange(UsageError, IndexError):
    """A step index outside the recording."""


class UnknownCamera(UsageError, KeyError):
    """A camera name the recording's model does not have."""


@dataclass
class Mismatch:
    """A value of the replay that differs from the recording: control step, what (a metric or array
    name), the recorded and the replayed value."""
    step: int
    what: str
    recorded: object
    replayed: object


class Replay:
    """A `Recording` replayed in `dm_control.mujoco.Physics` (see the module doc): seek to a step,
    read joint angles and target positions, check that the replay reproduces the recorded coverage
    and metrics.

    Args:
        rec: The recording, from `load_recording` (which validates a file) or built in memory.

    Raises:
        RecordingError: Its XML does not compile, or its arrays do not fit its model.
    """
    def __init__(self, rec: Recording):
        self.rec = rec
        try:
            self.physics = dm_mujoco.Physics.from_xml_string(rec.xml)
        except Exception as err:
            raise RecordingError(f"the recording's XML does not compile: {err}") from None
        self.cfg = from_json(rec.config_json)
        m = self.physics.model
        if (m.nq, m.nu, m.nmocap) != (rec.qpos.shape[1], rec.ctrl.shape[1], rec.mocap_pos.shape[1]):
            raise RecordingError("the recording's arrays do not fit its own model (nq, nu, nmocap "
                                 f"{(m.nq, m.nu, m.nmocap)}); the file is inconsistent")
        names = [m.id2name(i, "camera") for i in range(m.ncam)]
        self.camera_names = list(rec.camera_names)
        self.all_cameras = names

    @classmethod
    def from_file(cls, path) -> Replay:
        """The replay of a recording file.

        Args:
            path: The recording's ``.npz`` file (validated by `load_recording`).

        Returns:
            Its `Replay`.

        Raises:
            RecordingError: The file is missing, corrupt or inconsistent.
        """
        return cls(load_recording(path))

    @property
    def steps(self) -> int:
        """Number of control steps T of the recording (steps are 0..T)."""
        return self.rec.steps

    def check_step(self, t: int) -> int:
        """``t`` as an int when it is a step of the recording (0..T).

        Args:
            t: The step, an int (not a bool) or NumPy integer.

        Returns:
            ``t`` as an int.

        Raises:
            StepOutOfRange: ``t`` is not an integer in 0..T.
        """
        if isinstance(t, bool) or not isinstance(t, (int, np.integer)) or not 0 <= t <= self.steps:
            raise StepOutOfRange(f"step {t!r} is out of range: this recording has steps 0..{self.steps}")
        return int(t)

    def check_camera(self, name: str) -> str:
        """``name`` when the recording's model has that camera.

        Args:
            name: A camera's MuJoCo name (``rig{i}/cam{i}`` or ``overview``).

        Returns:
            ``name``, unchanged.

        Raises:
            UnknownCamera: The model has no camera of that name.
        """
        if name not in self.all_cameras:
            raise UnknownCamera(f"unknown camera {name!r}; this recording has {self.all_cameras}")
        return name

    def seek(self, t: int):
        """Set qpos, mocap and ctrl of step t and run forward.

        Args:
            t: The step, 0..T (0: after the reset).

        Returns:
            The replay's `dm_control.mujoco.Physics`, in the state after step t.

        Raises:
            StepOutOfRange: ``t`` is not a step of the recording.
        """
        t = self.check_step(t)
        p = self.physics
        p.data.qpos[:] = self.rec.qpos[t]
        p.data.mocap_pos[:] = self.rec.mocap_pos[t]
        p.data.ctrl[:] = self.rec.ctrl[t]
        p.forward()
        return p

    def joint_angles(self, t: int) -> dict[str, tuple[float, float]]:
        """The rig cameras' joint angles at step ``t``.

        Args:
            t: The step, 0..T.

        Returns:
            {camera name: (pan, tilt)} in radians.
        """
        p = self.seek(t)
        q = p.named.data.qpos
        return {c: (float(q[c.split("/")[0] + "/pan"][0]), float(q[c.split("/")[0] + "/tilt"][0]))
                for c in self.camera_names}

    def target_positions(self, t: int) -> dict[str, np.ndarray]:
        """The targets' positions at step ``t``.

        Args:
            t: The step, 0..T.

        Returns:
            {target name: (3,) position in metres}.
        """
        p = self.seek(t)
        return {n: p.named.data.xpos[n].copy() for n in self.rec.target_names}

    def recompute(self, t: int):
        """The geometry (coverage, metrics) of step t from the replayed physics.

        Args:
            t: The step, 0..T.

        Returns:
            The `amot_mj.sim.core.Geometry` of step t (line of sight where the config has
            occluders).
        """
        p = self.seek(t)
        d = p.named.data
        cam_xpos = np.array([d.cam_xpos[c] for c in self.camera_names])
        cam_xmat = np.array([d.cam_xmat[c] for c in self.camera_names])
        mids = [p.model.body(n).mocapid[0] for n in self.rec.target_names]
        pos = p.data.mocap_pos[mids]
        visible = (line_of_sight(p.model.ptr, p.data.ptr, cam_xpos, pos)
                   if self.cfg.occluders else None)
        rec, present = self.rec, None
        if rec.cams_present is not None and rec.targets_present is not None:
            present = (np.asarray(rec.cams_present[t]), np.asarray(rec.targets_present[t]))
        return observe_state(self.cfg, cam_xpos, cam_xmat, pos, visible, present)

    def check(self) -> list[Mismatch]:
        """Recompute every step and compare with the recording; [] when all match: the coverage
        exactly, the metrics to 1e-12 (numpy builds differ in the last bits of their trig).

        Returns:
            A `Mismatch` for every coverage matrix and metric that differs, in step order.
        """
        out = []
        for t in range(self.steps + 1):
            obs = self.recompute(t)
            if not np.array_equal(obs.covered, self.rec.coverage_matrix[t]):
                out.append(Mismatch(t, "coverage_matrix", self.rec.coverage_matrix[t].astype(int),
                                    obs.covered.astype(int)))
            for k in METRIC_KEYS:
                if not abs(obs.metrics[k] - float(getattr(self.rec, k)[t])) <= METRIC_ATOL:
                    out.append(Mismatch(t, k, float(getattr(self.rec, k)[t]), obs.metrics[k]))
        return out

    def summary_rows(self):
        """One row per recorded step, 0..T.

        Yields:
            (step, vdm2c, {target name: [names of the cameras covering it]}).
        """
        for t in range(self.steps + 1):
            cov = self.rec.coverage_matrix[t]
            yield t, float(self.rec.vdm2c[t]), {
                tn: [self.camera_names[i] for i in np.flatnonzero(cov[:, j])]
                for j, tn in enumerate(self.rec.target_names)}
