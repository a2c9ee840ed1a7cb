"""Recording a rollout: `Recorder` collects an episode step by step, `record_rollout` runs one."""

from __future__ import annotations

import numpy as np

from amot_mj.render.recording.schema import METRIC_KEYS, PER_STEP, PRESENCE, Recording


class Recorder:
    """Collects a `MultiCameraEnv` rollout: pass ``recorder.on_step`` to
    `amot_mj.evaluate.run_episode`, which calls it after reset (actions None) and every step.

    Args:
        method: The name of the method that acts, stored in the recording.
        seed: The episode's reset seed, stored in the recording.
    """

    def __init__(self, method: str, seed: int):
        self.method, self.seed = method, seed
        self.rows: dict[str, list] = {k: [] for k in PER_STEP + PRESENCE}
        self.has_assignment = False
        self.env = None

    def on_step(self, env, policy, actions, infos, met) -> None:
        """Record the state after a reset or a step: joints, targets, setpoints, the agents'
        actions, the policy's assignment (if it has one), coverage and metrics.

        Args:
            env: The `MultiCameraEnv` after the reset or step.
            policy: The policy that acts; its ``assignment()`` is read after a step (None: it
                has none).
            actions: {agent: action} of the step's live agents; None after the reset (stored
                as -1, as is the action of a camera that is absent or has failed).
            infos: The step's infos (not read).
            met: The step's metrics (not read; they come from ``env.geometry``).
        """
        self.env = env
        n, m = env.sim.n, env.sim.m
        assignment = policy.assignment() if actions is not None else None
        if assignment is not None:
            self.has_assignment = True
        else:
            assignment = np.zeros((n, m), dtype=bool)
        if actions is None:
            arr = np.full(n, -1, dtype=np.int64)
        else:
            arr = np.array([actions.get(a, -1) for a in env.possible_agents], dtype=np.int64)
        d, g, r = env.data, env.geometry, self.rows
        r["qpos"].append(d.qpos.copy())
        r["mocap_pos"].append(d.mocap_pos.copy())
        r["ctrl"].append(d.ctrl.copy())
        r["actions"].append(arr)
        r["assignment"].append(np.asarray(assignment, dtype=bool).copy())
        r["coverage_matrix"].append(g.covered.copy())
        r["cams_present"].append(env.sim.cams_present.copy())
        r["targets_present"].append(env.sim.targets_present.copy())
        for k in METRIC_KEYS:
            r[k].append(g.metrics[k])

    def recording(self) -> Recording:
        """The `Recording` of what was collected so far.

        Returns:
            The recording, one row per call of `on_step`.

        Raises:
            RuntimeError: `on_step` was not called yet.
        """
        from amot_mj.sim.arena import camera_name

        env = self.env
        if env is None:
            raise RuntimeError("nothing recorded yet")
        return Recording(
            xml=env.sim.xml, config_json=env.cfg.to_json(), method=self.method,
            preset=env.cfg.name, seed=self.seed,
            camera_names=[camera_name(i) for i in range(env.sim.n)],
            target_names=[f"target{j}" for j in range(env.sim.m)],
            has_assignment=self.has_assignment,
            **{k: np.array(v) for k, v in self.rows.items()})


def record_rollout(cfg, method: str, seed: int, path=None, progress: bool = False) -> Recording:
    """Run one episode of ``method`` on ``cfg`` in a `MultiCameraEnv` and record it.

    Args:
        cfg: The config of the environment.
        method: The method's name (`amot_mj.policies.make_policy`).
        seed: The episode's seed.
        path: Where a trained method loads its weights from (a run or policy folder); None:
            the policy shipped for the preset. An untrained method takes none.
        progress: Show a progress bar over its control steps.

    Returns:
        The episode's `Recording` (T + 1 rows).
    """
    from amot_mj.envs import MultiCameraEnv
    from amot_mj.evaluate import run_episode
    from amot_mj.policies import make_policy

    env = MultiCameraEnv(cfg)
    policy = make_policy(method, env, path=path)
    rec = Recorder(method, seed)
    if not progress:
        run_episode(env, policy, seed, on_step=rec.on_step)
        return rec.recording()
    from tqdm.auto import tqdm

    with tqdm(total=cfg.episode_steps + 1, desc=f"record {method} {cfg.name}", unit="step",
              leave=False) as bar:
        def on_step(*args, **kwargs):
            rec.on_step(*args, **kwargs)
            bar.update(1)
        run_episode(env, policy, seed, on_step=on_step)
    return rec.recording()
