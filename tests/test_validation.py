"""Every entry point validates what it is given: configs, actions, custom executors, physics."""

import math

import mujoco
import numpy as np
import pytest

from amot_mj.config import RIG_MIN_INERTIA, STABILITY_LIMIT, Config, load_config
from amot_mj.envs import CoordinatorEnv, ExecutorEnv, MultiCameraEnv
from amot_mj.errors import ConfigError, PhysicsError
from amot_mj.layouts import perimeter_mounts
from amot_mj.sim import Simulation


# ---- MultiCameraEnv.step_array ----
@pytest.mark.parametrize("bad,err", [([4.7, 4, 4, 4], TypeError), ([9, 4, 4, 4], ValueError),
                                     ([-1, 4, 4, 4], ValueError), ([4, 4, 4], ValueError),
                                     (4, ValueError), (np.full((4, 1), 4), ValueError),
                                     (np.array([True, False, True, True]), TypeError)])
def test_step_array_validates(bad, err):
    env = MultiCameraEnv(load_config("n4m5"))
    env.reset(seed=0)
    q = env.data.qpos.copy()
    with pytest.raises(err, match="actions"):
        env.step_array(bad)
    assert np.array_equal(env.data.qpos, q) and env.sim.t == 0  # nothing ran


def test_step_array_stops_at_episode_end():
    env = MultiCameraEnv(load_config("n4m5", episode_steps=3))
    env.reset(seed=0)
    for _ in range(3):
        env.step_array(np.full(4, 4))
    with pytest.raises(RuntimeError, match="reset"):
        env.step_array(np.full(4, 4))
    assert env.sim.t == 3


# ---- CoordinatorEnv with a custom executor ----
class BadExecutor:
    def __init__(self, out):
        self.out = out

    def reset(self, seed=None):
        pass

    def act(self, rp, assignment):
        return self.out


@pytest.mark.parametrize("out,err", [(np.full(4, 9), ValueError), (np.full(4, -1), ValueError),
                                     (np.full(4, 4.0), TypeError), (np.full(3, 4), ValueError),
                                     (None, ValueError)])
def test_coordinator_validates_executor_actions(out, err):
    env = CoordinatorEnv(load_config("n4m5"), executor=BadExecutor(out))
    env.reset(seed=0)
    pan = env.sim.pan_idx.copy()
    with pytest.raises(err, match="executor BadExecutor"):
        env.step(np.ones(20, dtype=np.int8))
    assert np.array_equal(env.sim.pan_idx, pan)  # the bad action never reached the servos


# ---- configs ----
@pytest.mark.parametrize("mounts,fragment", [
    ([[50, 0], [100, 50], [50, 50], [0, 50]], "inside the arena"),
    ([[50, 0], [100, 50], [50, 0], [0, 50]], "share the mount"),
])
def test_mounts_must_be_on_the_boundary_and_distinct(mounts, fragment):
    with pytest.raises(ConfigError, match=fragment):
        load_config("n4m5", mounts=mounts)


def test_replace_rederives_perimeter_mounts():
    cfg = load_config("n4m5")
    big = cfg.replace(arena_size=200)
    assert big.mounts == perimeter_mounts(4, 200.0)
    six = cfg.replace(n_cameras=6)
    assert six.mounts == load_config("n4m5", n_cameras=6).mounts and len(six.mounts) == 6
    explicit = load_config("n4m5", mounts=[[0, 10], [100, 20], [30, 100], [0, 90]])
    assert explicit.replace(episode_steps=7).mounts == explicit.mounts  # explicit mounts stay
    with pytest.raises(ConfigError, match="mounts has 4 entries"):
        explicit.replace(n_cameras=6)


@pytest.mark.parametrize("name", [None, "", 5, ["n4m5"]])
def test_name_must_be_a_string(name):
    with pytest.raises(ConfigError, match="config field name"):
        load_config("n4m5", name=name)


@pytest.mark.parametrize("overrides", [{"timestep": 0.05}, {"servo_kp": 1e5},
                                       {"timestep": 0.02, "servo_kp": 5000}])
def test_unstable_physics_is_refused_at_config_time(overrides):
    with pytest.raises(ConfigError, match="servo_kp.*timestep"):
        load_config("n4m5", **overrides)


def test_rig_inertia_constant_matches_the_model():
    sim = Simulation(load_config("n4m5"))
    mujoco.mj_forward(sim.model, sim.data)
    full = np.zeros((sim.model.nv, sim.model.nv))
    mujoco.mj_fullM(sim.model, sim.data, full)
    assert np.diag(full).min() == pytest.approx(RIG_MIN_INERTIA, rel=0.01)


def test_stability_limit_is_safe():
    # the stiffest servo the config accepts at the default timestep runs clean
    kp = 0.999 * STABILITY_LIMIT * RIG_MIN_INERTIA / 0.005 ** 2
    sim = Simulation(load_config("n6m6", servo_kp=kp))
    sim.reset(np.random.default_rng(0))
    rng = np.random.default_rng(1)
    for _ in range(300):
        sim.step(rng.integers(0, 9, sim.n))
    assert not sim.data.warning.number.any()
    assert math.degrees(np.abs(sim.joint_angles - sim.setpoints).max()) < 1.0


def test_unstable_simulation_raises_naming_the_settings():
    env = MultiCameraEnv(load_config("n4m5"))
    env.reset(seed=0)
    # a model edited after validation (here: a far too stiff servo) diverges
    env.model.actuator_gainprm[:, 0] = 1e7
    env.model.actuator_biasprm[:, 1] = -1e7
    with pytest.raises(PhysicsError, match="timestep=0.005.*servo_kp"):
        for _ in range(20):
            env.step({a: 8 for a in env.agents})


def test_config_default_is_valid_and_frozen_values_are_typed():
    cfg = Config()
    assert isinstance(cfg.n_cameras, int) and isinstance(cfg.timestep, float)
    assert load_config("n4m5", n_cameras=np.int64(6)).n_cameras == 6


# ---- returned values are not views of internal state ----
def test_coordinator_observation_is_a_copy():
    env = CoordinatorEnv(load_config("n4m5"))
    obs, _ = env.reset(seed=0)
    before = env._rp.copy()
    obs[:] = 123.0
    assert np.array_equal(env._rp, before)
    obs2, *_ = env.step(np.ones(20, dtype=np.int8))
    obs2[:] = -5.0
    assert not np.any(env._rp == -5.0)


def test_multi_camera_infos_and_observations_are_not_shared():
    env = MultiCameraEnv(load_config("n4m5", episode_steps=5))
    obs, infos = env.reset(seed=0)
    assert infos["cam0"] is not infos["cam1"]
    obs, _, _, _, infos = env.step({a: 4 for a in env.agents})
    assert infos["cam0"] is not infos["cam1"]
    infos["cam0"]["vdm2c"] = -1.0
    assert infos["cam1"]["vdm2c"] != -1.0
    with pytest.raises(ValueError, match="read-only"):
        infos["cam0"]["coverage_matrix"][0, 0] = True
    with pytest.raises(ValueError, match="read-only"):
        obs["cam0"][0] = 99.0
    state = env.state()
    state[:] = 0.0
    assert env.state().any()


def test_executor_render_draws_the_moved_mount():
    env = ExecutorEnv(load_config("n4m5"), k=1, render_mode="rgb_array")
    moved = []
    for seed in range(4):
        env.reset(seed=seed)
        env.render()
        r = env._renderer
        cam = r.cams[0]
        assert np.allclose(r.data.cam_xpos[cam], env.sim.cam_xpos[0], atol=1e-9)
        assert np.allclose(r.data.cam_xmat[cam], env.sim.cam_xmat[0], atol=1e-9)
        moved.append(tuple(np.round(env.sim.cam_xpos[0], 6)))
    assert len(set(moved)) > 1  # the mount really moved between episodes
    env.close()


def test_missing_mujoco_is_named_as_a_missing_package_not_a_gl_problem():
    import subprocess
    import sys

    code = "import sys; sys.modules['mujoco'] = None; import amot_mj"
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=60)
    assert out.returncode != 0
    assert "needs the mujoco package" in out.stderr and "OpenGL" not in out.stderr


class _Fails:
    """A picklable env factory whose env raises on its third step (or at creation)."""

    def __init__(self, at_creation: bool = False):
        self.at_creation = at_creation

    def __call__(self):
        import gymnasium as gym
        import numpy as np

        if self.at_creation:
            raise OSError("no such arena")

        class Env(gym.Env):
            observation_space = gym.spaces.Box(-1, 1, (2,))
            action_space = gym.spaces.Discrete(2)

            def reset(self, *, seed=None, options=None):
                self.t = 0
                return np.zeros(2, np.float32), {}

            def step(self, action):
                self.t += 1
                if self.t == 3:
                    raise ValueError("boom in step 3")
                return np.zeros(2, np.float32), 0.0, False, False, {}
        return Env()


def test_a_failing_copy_in_a_worker_process_is_reported_with_its_error():
    import numpy as np

    from amot_mj.runtime.workers import ShardedVecEnv, WorkerError

    vec = ShardedVecEnv([_Fails(), _Fails()], workers=2)
    try:
        vec.reset()
        vec.step(np.zeros(2, dtype=np.int64))
        vec.step(np.zeros(2, dtype=np.int64))
        with pytest.raises(WorkerError, match="boom in step 3"):
            vec.step(np.zeros(2, dtype=np.int64))
    finally:
        vec.close()
    with pytest.raises(WorkerError, match="no such arena"):
        ShardedVecEnv([_Fails(at_creation=True)], workers=1)


def test_a_bad_action_in_a_marl_worker_names_the_problem():
    import numpy as np

    from amot_mj.marl.team_envs import ShardedVecMultiCamera
    from amot_mj.runtime.workers import WorkerError

    vec = ShardedVecMultiCamera(load_config("n4m5", episode_steps=5), 2, seed=0, workers=2)
    try:
        vec.reset()
        with pytest.raises(WorkerError, match="0..8"):
            vec.step(np.full((2, 4), 9))
    finally:
        vec.close()
