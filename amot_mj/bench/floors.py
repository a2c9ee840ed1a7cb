"""The floors: bare loops over the same MuJoCo model as a measured env, on the states it visits.

`visited_frames` (and `visited_batch_frames` for a `amot_mj.sim.world.World`) records the states a subject
visits in a first pass, which is also its warm-up; `floor_fn` (and `floor_batch_fn`) then runs
``mj_step`` with the same substeps and the sensing core on those states.
"""

from __future__ import annotations

import numpy as np

from amot_mj.sim.core import observe_state


def visited_frames(env, run, steps: int) -> list:
    """(cam_xpos, cam_xmat, target_pos) after every physics step of ``steps`` env steps: the
    states the env visits, for its floor to sense (so the floor's sensing, whose cost depends on
    what is covered, works on the env's own states rather than on one frozen pose).

    Args:
        env: The measured environment; its ``sim.step`` is wrapped for the pass.
        run: The env's ``run(n)`` (`amot_mj.bench.subjects`).
        steps: The env steps of the pass (also the warm-up).

    Returns:
        One (cam_xpos (n, 3), cam_xmat (n, 9), target_pos (m, 3)) copy per call of the
        simulation's ``step``, in order.
    """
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
    reconstruction) on the next of the env's visited frames.

    Args:
        sim: The env's `amot_mj.sim.simulation.Simulation` (its model, data and config).
        frames: The env's visited states (`visited_frames`), sensed in turn (cycled).
        per_step: Physics-and-sensing steps per timed step (CoordinatorEnv:
            ``coordinator_period``).
        reconstruct: Also reconstruct every target from its detections
            (`amot_mj.reconstruction.measure`).
        executor: ``executor(observation)``, the executor's own arithmetic, run on each
            `amot_mj.sim.core.Geometry` (CoordinatorEnv's floor counts it); None: none.

    Returns:
        ``run(steps)``, the floor of ``steps`` timed steps; it goes on through ``frames``
        from call to call.
    """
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


def visited_batch_frames(world, run, steps: int) -> list:
    """`visited_frames` for a `World`: the stacked frames every batched step senses.

    Args:
        world: The vector env's `amot_mj.sim.world.World`; its ``observe`` is wrapped for the
            pass.
        run: The vector env's ``run(n)``.
        steps: The batched steps of the pass (also the warm-up).

    Returns:
        One (cam_xpos (E, n, 3), cam_xmat (E, n, 9), target_pos (E, m, 3)) copy per call of
        ``observe``, in order.
    """
    frames, observe = [], world.observe

    def recording(rows=slice(None)):
        out = observe(rows)
        frames.append(tuple(a.copy() for a in world.physics.frames(rows)))
        return out
    world.observe = recording
    try:
        run(steps)
    finally:
        del world.observe
    return frames


def floor_batch_fn(world, frames):
    """The batched rows' floor: ``mj_step`` with the substeps for every world, then one batched
    call of the sensing core on the next of the visited frames (occluders: each world's
    rays).

    Args:
        world: The vector env's `amot_mj.sim.world.World` (host physics).
        frames: Its visited states (`visited_batch_frames`), sensed in turn (cycled).

    Returns:
        ``run(steps)``, the floor of ``steps`` batched steps; it goes on through ``frames``
        from call to call.
    """
    import mujoco

    physics, cfg = world.physics, world.cfg
    pairs = list(zip(physics.models, physics.datas, strict=True))
    pos_k = [0]

    def run(steps):
        k = pos_k[0]
        for _ in range(steps):
            for model, data in pairs:
                mujoco.mj_step(model, data, nstep=cfg.substeps)
            xpos, xmat, pos = frames[k % len(frames)]
            k += 1
            observe_state(cfg, xpos, xmat, pos, physics.line_of_sight(slice(None), xpos, pos))
        pos_k[0] = k
    return run
