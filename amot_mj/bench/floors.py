"""The floors: bare loops over the same MuJoCo model as a measured env, on the states it visits.

`visited_frames` (and `visited_batch_frames` for a `SimBatch`) records the states a subject
visits in a first pass, which is also its warm-up; `floor_fn` (and `floor_batch_fn`) then runs
``mj_step`` with the same substeps and the sensing core on those states.
"""

from __future__ import annotations

import numpy as np

from amot_mj.sim.simulation import observe_state


def visited_frames(env, run, steps: int) -> list:
    """(cam_xpos, cam_xmat, target_pos) after every physics step of ``steps`` env steps: the
    states the env visits, for its floor to sense (so the floor's sensing, whose cost depends on
    what is covered, works on the env's own states rather than on one frozen pose)."""
    sim, frames = env.sim, []
    step = sim.step

    def recording(actions):
        out = step(actions)
        frames.append((sim.cam_xpos.copy(), sim.cam_xmat.copy(), sim.target_pos.copy()))
        return out
    sim.step = recording
    try:
        run(steps)
    finally:
        del sim.step
    return frames


def floor_fn(sim, frames, per_step: int = 1, reconstruct: bool = False, executor=None):
    """The bare loop: ``mj_step`` with the env's substeps, then the sensing core (and the
    reconstruction) on the next of the env's visited ``frames``; ``executor(observation)``, where
    given, is the executor's own arithmetic (CoordinatorEnv's floor counts it)."""
    import mujoco  # after amot_mj, which picks the headless GL backend

    from amot_mj import reconstruction

    m, d, cfg = sim.model, sim.data, sim.cfg
    rng = np.random.default_rng(0)
    pos_k = [0]

    def run(steps):
        k = pos_k[0]
        for _ in range(steps):
            for _ in range(per_step):
                mujoco.mj_step(m, d, nstep=cfg.substeps)
                xpos, xmat, pos = frames[k % len(frames)]
                k += 1
                g = observe_state(cfg, xpos, xmat, pos, sim.line_of_sight(pos, xpos))
                if reconstruct:
                    reconstruction.measure(cfg, xpos, xmat, pos, g.covered, rng)
                if executor is not None:
                    executor(g)
        pos_k[0] = k
    return run


def visited_batch_frames(batch, run, steps: int) -> list:
    """`visited_frames` for a `SimBatch`: the stacked frames every batched step senses."""
    frames, observe = [], batch.observe

    def recording():
        out = observe()
        frames.append((batch._xpos.copy(), batch._xmat.copy(), batch._pos.copy()))
        return out
    batch.observe = recording
    try:
        run(steps)
    finally:
        del batch.observe
    return frames


def floor_batch_fn(batch, frames):
    """The batched rows' floor: ``mj_step`` with the substeps for every copy, then one batched
    call of the sensing core on the next of the visited ``frames`` (occluders: each copy's rays)."""
    import mujoco

    from amot_mj.sim.simulation import line_of_sight

    sims, cfg = batch.sims, batch.cfg
    pos_k = [0]

    def run(steps):
        k = pos_k[0]
        for _ in range(steps):
            for s in sims:
                mujoco.mj_step(s.model, s.data, nstep=cfg.substeps)
            xpos, xmat, pos = frames[k % len(frames)]
            k += 1
            visible = None
            if batch._occluded:
                visible = np.stack([line_of_sight(s.model, s.data, xpos[i], pos[i])
                                    for i, s in enumerate(sims)])
            observe_state(cfg, xpos, xmat, pos, visible)
        pos_k[0] = k
    return run
