"""The settings of every trainer: one dataclass each, the one source of its defaults.

`ExecutorSettings` (phase 1, `amot-mj train-executor`), `CoordinatorSettings` (phase 2,
`amot-mj train-coordinator`) and `MARLSettings` (MAPPO and MADDPG, `amot-mj train-marl`). The
command line parses its arguments into them (each field is a ``--flag``, its help the field's),
and a sweep file's ``args`` for a trainer are checked against the same fields
(`amot_mj.sweep.schema`). ``SETTINGS`` maps each trainer's command module to its dataclass.
"""

from __future__ import annotations

from dataclasses import dataclass

from amot_mj.cli import arg, set_arg

__all__ = ["SETTINGS", "CoordinatorSettings", "ExecutorSettings", "MARLSettings"]


@dataclass
class ExecutorSettings:
    """Train executors for k = 1..K targets; each under runs/<run_name>/k<k>/."""

    k: list[int] = arg(default_factory=lambda: [1, 2, 3], help="numbers of targets to train for")
    preset: str = arg("n4m5", "config preset or YAML (executors use its optics and ranges only)")
    run_name: str = arg("executors", "run folder name under --runs-dir")
    runs_dir: str = arg("runs", "where run folders live")
    total_steps: int = arg(300_000, "environment steps per executor model")
    algo: str = arg("ppo", "ppo or dqn")
    n_envs: int = arg(8, "parallel environment copies")
    workers: int = arg(0, "processes that step the copies (0: all in this process; 2 on a "
                          "2-core machine for one run; the same results either way)")
    batch: bool = arg(True, "step the in-process copies as one batch (ExecutorVecEnv: the same "
                      "numbers as one by one, ~1.5x faster runs); --no-batch: one by one")
    seed: int = arg(0, "training seed")
    episode_steps: int = arg(200, "executor episode length (control steps)")
    set: list[str] = set_arg()
    targets: str = arg("anywhere", "initial targets: anywhere, coverable (a set one pose covers) "
                       "or mixed (config field executor_targets)")
    beta: float | None = arg(None, "movement cost weight of the executor reward (eq. 3; default: "
                             "the preset's, 0.01)")
    alpha: float | None = arg(None, "alpha_max of eq. 4-5 as a multiple of the half FoV "
                              "(default 1)")
    cover_bonus: float | None = arg(None, "beyond the paper: weight lambda of the share of the k "
                                    "targets covered, added to eq. 3-5 (default 0: eq. 3-5 alone)")
    learning_rate: float = arg(3e-4, "Adam learning rate of PPO (or DQN)")
    bc_steps: int = arg(0, "warm start: first imitate the scripted tracker on this many "
                        "demonstration steps (they count toward the budget), then PPO")
    bc_epochs: int = arg(20, "behaviour-cloning epochs over the demonstrations")
    bc_centre: str = arg("mean", "what the cloned tracker centres: the targets' mean (the "
                         "scripted tracker) or their midrange (keeps the outermost in view)")
    bc_noise: float = arg(0.3, "share of demonstration steps that execute a random action "
                          "(labelled with the tracker's)")
    checkpoint_every: int = arg(20_000, "steps between atomic checkpoints")
    eval_every: int = arg(25_000, "steps between best-model evaluations")
    eval_episodes: int = arg(5, "validation episodes per evaluation")
    net_arch: list[int] = arg(default_factory=lambda: [64, 64], help="hidden layer sizes")
    resume: bool = arg(False, "continue an interrupted run from its latest checkpoint")
    progress: bool = arg(True, "show a progress bar")
    stop_after: int | None = arg(None, "stop after this many new steps (testing interruption)")


@dataclass
class CoordinatorSettings:
    """Train the coordinator of one preset; saves under runs/<run_name>/."""

    preset: str = arg("n4m5", "config preset or YAML path")
    set: list[str] = set_arg()
    executors: str = arg("runs/executors", "folder of executor runs (k1/ k2/ ...) or shipped k*.pt")
    run_name: str | None = arg(None, "run folder name (default: coordinator_<preset>)")
    runs_dir: str = arg("runs", "where run folders live")
    total_steps: int = arg(40_000, "coordinator decisions (each = coordinator_period control steps)")
    n_envs: int = arg(4, "parallel environment copies")
    workers: int = arg(0, "processes that step the copies (0: all in this process; 2 on a "
                          "2-core machine for one run; the same results either way)")
    batch: bool = arg(True, "step the in-process copies' physics and sensing as one batch "
                      "(CoordinatorVecEnv: the same numbers as one by one); --no-batch: one by "
                      "one")
    seed: int = arg(0, "training seed")
    checkpoint_every: int = arg(4_000, "decisions between atomic checkpoints")
    eval_every: int = arg(4_000, "decisions between best-model evaluations")
    eval_episodes: int = arg(4, "validation episodes per evaluation")
    policy: str = arg("pairwise", "pairwise (structured, shared per camera-target pair) or mlp")
    hidden: int = arg(64, "hidden width of the pairwise policy")
    row_context: bool = arg(False, "pairwise policy also sees camera i's whole row rp_{i,:}")
    credit: str = arg("joint", "policy-gradient credit: joint (SB3 PPO, one advantage for every "
                      "bit) or per-target (each bit g_ij learns from target j's advantage; "
                      "amot_mj/train/factored.py)")
    mask_range: bool = arg(False, "pairwise policy never assigns a target beyond a camera's range "
                           "(plus one period's walk)")
    net_arch: list[int] = arg(default_factory=lambda: [128, 128], help="hidden sizes (mlp policy)")
    learning_rate: float = arg(3e-4, "Adam learning rate")
    gamma: float = arg(0.95, "discount per coordinator decision")
    n_steps: int = arg(128, "PPO rollout length per environment copy")
    batch_size: int = arg(128, "PPO minibatch size")
    ent_coef: float = arg(0.0, "PPO entropy bonus")
    bc_decisions: int = arg(0, "variant: first imitate the Oracle's assignment on this many "
                            "decisions (behaviour cloning), then PPO; 0 = the paper's recipe")
    bc_epochs: int = arg(20, "behaviour-cloning epochs over the demonstrations")
    resume: bool = arg(False, "continue an interrupted run from its latest checkpoint")
    progress: bool = arg(True, "show a progress bar")
    stop_after: int | None = arg(None, "stop after this many new steps (testing interruption)")


@dataclass
class MARLSettings:
    """Train a multi-agent baseline (every camera an agent, shared VDM2C reward)."""

    algo: str = arg("mappo", "mappo or maddpg")
    preset: str = arg("n4m5", "config preset or YAML path")
    set: list[str] = set_arg()
    run_name: str | None = arg(None, "run folder name (default: <algo>_<preset>)")
    runs_dir: str = arg("runs", "where run folders live")
    total_steps: int = arg(500_000, "environment control steps (all copies together)")
    n_envs: int = arg(8, "environment copies (in process)")
    hidden: int = arg(64, "hidden layer width")
    lr: float | None = arg(None, "Adam learning rate (MAPPO: actor and critic, default 5e-4; "
                           "MADDPG: actors, default 5e-4)")
    critic_lr: float | None = arg(None, "MADDPG critic learning rate (default 1e-3)")
    gamma: float = arg(0.95, "discount per control step")
    ent_coef: float | None = arg(None, "MAPPO entropy bonus (default 0.01)")
    explore_eps: float | None = arg(None, "MADDPG chance of a uniform random action while "
                                    "collecting (default 0.1)")
    eval_every: int = arg(50_000, "control steps between best-checkpoint validations (and one "
                          "at the end): best/policy.* holds the best validation VDM2C")
    eval_episodes: int = arg(10, "validation episodes per best-checkpoint validation")
    bc_steps: int = arg(0, "MAPPO + imitation: first clone the scripted policy (pair rule + "
                        "midrange tracker) on this many demonstration control steps, counted in "
                        "--total-steps; 0 = plain MAPPO")
    bc_epochs: int = arg(20, "behaviour-cloning epochs over the demonstrations")
    seed: int = arg(0, "training seed")
    checkpoint_every: int = arg(50_000, "steps between atomic checkpoints")
    backend: str = arg("native", "native (MultiCameraEnv copies) or warp (MuJoCo Warp worlds; "
                       "MAPPO only; needs the [gpu] extra)")
    num_worlds: int | None = arg(None, "worlds of the warp backend (default: --n-envs)")
    device: str = arg("cpu", "warp backend device: cpu or cuda")
    workers: int = arg(0, "processes that step the native copies (0: all in this process; 2 on "
                       "a 2-core machine for one run; the same results either way)")
    batch: bool = arg(True, "step the in-process native copies as one batch (the same numbers "
                      "as one by one, faster); --no-batch: one by one")
    resume: bool = arg(False, "continue an interrupted run from its latest checkpoint")
    progress: bool = arg(True, "show a progress bar")
    stop_after: int | None = arg(None, "stop after this many new steps (testing interruption)")


SETTINGS = {"train_executor": ExecutorSettings, "train_coordinator": CoordinatorSettings,
            "train_marl": MARLSettings}
