"""The settings of every trainer: one dataclass each, the one source of its defaults.

`ExecutorSettings` (phase 1, `amot-mj train-executor`), `CoordinatorSettings` (phase 2,
`amot-mj train-coordinator`) and `MARLSettings` (MAPPO and MADDPG, `amot-mj train-marl`). The
command line parses its arguments into them (each field is a ``--flag``, its help the field's),
and a sweep file's ``args`` for a trainer are checked against the same fields
(`amot_mj.sweep.schema`). Each has a ``check()`` that holds every rule of its values (a
`UsageError` naming the flag and what is allowed): the command line, the sweep's jobs and the
trainer (`amot_mj.trainers`) all call it. ``SETTINGS`` maps each trainer's command module to its
dataclass.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import ClassVar

from amot_mj.cli import arg, check_range, check_training_args, set_arg
from amot_mj.errors import UsageError
from amot_mj.train.marl_rules import check_entity, check_maddpg_knobs, check_mappo_knobs

__all__ = ["SB3_N_STEPS", "SETTINGS", "CoordinatorSettings", "ExecutorSettings", "MARLSettings"]

SB3_N_STEPS = 256  # SB3 PPO's rollout per environment copy where a run does not set n_steps


def _bc_epochs_arg():
    """The cloning's epoch limit, the same flag in every trainer that clones."""
    return arg(200, "the most behaviour-cloning epochs over the demonstrations; cloning stops "
               "earlier once the held-out loss stops falling (--bc-patience)")


def _bc_patience_arg():
    """The cloning's stopping rule, the same flag in every trainer that clones."""
    return arg(5, "stop cloning after this many epochs in a row in which the cloning loss on "
               "the held-out demonstrations (the last tenth) fell by less than a relative "
               "1e-3; the best epoch's weights are kept")


def _bc_eval_episodes_arg():
    """The before-RL report's episodes, the same flag in every trainer that clones."""
    return arg(10, "validation episodes that score the clone beside its teacher before RL "
               "(bc.json); 0: none")


@dataclass
class ExecutorSettings:
    """Train executors for k = 1..K targets; each under runs/<run_name>/k<k>/."""

    EXAMPLES: ClassVar[tuple[str, ...]] = (
        "amot-mj train-executor --k 1 2 3 --total-steps 300000",
        "amot-mj train-executor --k 2 --bc-steps 20000 --run-name executors_bc",
        "amot-mj train-executor --k 1 2 3 --resume        # continue an interrupted run")

    k: list[int] = arg(default_factory=lambda: [1, 2, 3], help="numbers of targets to train for")
    preset: str = arg("n4m5", "config preset or YAML (executors use its optics and ranges only)")
    run_name: str = arg("executors", "run folder name under --runs-dir")
    runs_dir: str = arg("runs", "where run folders live", path=True)
    total_steps: int = arg(300_000, "environment steps per executor model")
    algo: str = arg("ppo", "the algorithm", choices=("ppo", "dqn"))
    n_envs: int = arg(8, "parallel environment copies")
    workers: int = arg(0, "processes that step the copies (0: all in this process; 2 on a "
                          "2-core machine for one run; the same results either way)")
    batch: bool = arg(True, "step the in-process copies as one batch (ExecutorVecEnv: the same "
                      "numbers as one by one, ~1.5x faster runs); --no-batch: one by one")
    seed: int = arg(0, "training seed")
    episode_steps: int = arg(200, "executor episode length (control steps)")
    set: list[str] = set_arg()
    targets: str = arg("anywhere", "initial targets: anywhere, coverable (a set one pose covers) "
                       "or mixed (config field executor_targets)",
                       choices=("anywhere", "coverable", "mixed"))
    beta: float | None = arg(None, "movement cost weight of the executor reward, eq. 3 "
                             "(default: the preset's, 0.01)")
    alpha: float | None = arg(None, "alpha_max of eq. 4-5 as a multiple of the half FoV "
                              "(default: 1)")
    cover_bonus: float | None = arg(None, "beyond the paper: weight lambda of the share of the k "
                                    "targets covered, added to eq. 3-5; 0: eq. 3-5 alone "
                                    "(default: 0)")
    learning_rate: float = arg(3e-4, "Adam learning rate of PPO (or DQN)")
    bc_steps: int = arg(0, "warm start: first imitate the scripted tracker on this many "
                        "demonstration steps (they count toward the budget), then PPO")
    bc_epochs: int = _bc_epochs_arg()
    bc_patience: int = _bc_patience_arg()
    bc_eval_episodes: int = _bc_eval_episodes_arg()
    bc_centre: str = arg("mean", "what the cloned tracker centres: the targets' mean (the "
                         "scripted tracker) or their midrange (keeps the outermost in view)",
                         choices=("mean", "midrange"))
    bc_noise: float = arg(0.3, "share of demonstration steps that execute a random action "
                          "(labelled with the tracker's)")
    checkpoint_every: int = arg(20_000, "steps between atomic checkpoints")
    eval_every: int = arg(25_000, "steps between best-model evaluations")
    eval_episodes: int = arg(5, "validation episodes per evaluation")
    net_arch: list[int] = arg(default_factory=lambda: [64, 64], help="hidden layer sizes")
    resume: bool = arg(False, "continue an interrupted run from its latest checkpoint")
    progress: bool = arg(True, "show a progress bar")
    stop_after: int | None = arg(None, "stop after this many new steps (testing interruption)",
                                 hidden=True)

    def check(self) -> ExecutorSettings:
        """Check every rule of these settings.

        Returns:
            The settings themselves, unchanged.

        Raises:
            UsageError: A value breaks a rule; it names the flag and what is allowed.
        """
        check_training_args(self)
        if not self.k:
            raise UsageError("--k needs at least one number of targets (for example --k 1 2 3)")
        from amot_mj.seeds import MAX_EXECUTOR_K

        for k in self.k:
            check_range("k", k, 1, MAX_EXECUTOR_K)
        twice = sorted({k for k in self.k if self.k.count(k) > 1})
        if twice:  # the second run of a k would stop on the first one's folder, after training
            raise UsageError(f"--k {' '.join(map(str, self.k))} names {twice} more than once; "
                             "give each number of targets once")
        if self.algo not in ("ppo", "dqn"):
            raise UsageError(f"--algo {self.algo!r} is not ppo or dqn")
        if self.bc_steps and self.algo != "ppo":
            raise UsageError("--bc-steps needs --algo ppo (an actor-critic policy)")
        check_range("bc_steps", self.bc_steps, 0, 10_000_000)
        check_range("bc_epochs", self.bc_epochs, 1, 1000)
        _check_cloning(self)
        from amot_mj.control import CENTRES

        if self.bc_centre not in CENTRES:
            raise UsageError(f"--bc-centre {self.bc_centre!r} is not one of {', '.join(CENTRES)}")
        if self.bc_centre != "mean" and not self.bc_steps:
            raise UsageError(f"--bc-centre {self.bc_centre} chooses the cloned tracker; it needs "
                             "--bc-steps N > 0 (cloning is off by default)")
        if not 0.0 <= self.bc_noise < 1.0:
            raise UsageError(f"--bc-noise {self.bc_noise} must be in [0, 1)")
        _check_workers(self.workers, self.n_envs)
        for w in self.net_arch:  # as the coordinator's: a width the policy files can hold
            check_range("net_arch", w, 1, 4096)
        if not 0.0 < self.learning_rate < 1.0:
            raise UsageError(f"--learning-rate {self.learning_rate} must be in (0, 1)")
        return self


@dataclass
class CoordinatorSettings:
    """Train the coordinator of one preset; saves under runs/<run_name>/."""

    EXAMPLES: ClassVar[tuple[str, ...]] = (
        "amot-mj train-coordinator --preset n4m5 --executors runs/executors",
        "amot-mj train-coordinator --preset n6m6 --credit per-target --total-steps 80000",
        "amot-mj train-coordinator --preset n4m5 --resume")

    preset: str = arg("n4m5", "config preset or YAML path")
    set: list[str] = set_arg()
    executors: str = arg("runs/executors", "folder of executor runs (k1/ k2/ ...) or shipped k*.pt",
                         path=True)
    run_name: str | None = arg(None, "run folder name (default: coordinator_<preset>)")
    runs_dir: str = arg("runs", "where run folders live", path=True)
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
    policy: str = arg("pairwise", "pairwise (structured, shared per camera-target pair), entity "
                      "(attention over the pairs: one set of weights for any layout; needed for "
                      "a layout distribution) or mlp", choices=("pairwise", "entity", "mlp"))
    hidden: int = arg(64, "hidden width of the pairwise or entity policy")
    blocks: int = arg(2, "entity policy: attention blocks (each over rows, then columns)")
    heads: int = arg(4, "entity policy: attention heads (a divisor of --hidden)")
    pooling: str = arg("meanmax", "entity policy: the critic's pooling of the pairs, meanmax "
                       "(their mean and max) or mean", choices=("meanmax", "mean"))
    row_context: bool = arg(False, "pairwise policy also sees camera i's whole row rp_{i,:}")
    credit: str = arg("joint", "policy-gradient credit: joint (SB3 PPO, one advantage for every "
                      "bit) or per-target (each bit g_ij learns from target j's advantage; "
                      "amot_mj/train/factored.py)", choices=("joint", "per-target"))
    mask_range: bool = arg(False, "pairwise policy never assigns a target beyond a camera's range "
                           "(plus one period's walk)")
    net_arch: list[int] = arg(default_factory=lambda: [128, 128], help="hidden sizes (mlp policy)")
    learning_rate: float = arg(3e-4, "Adam learning rate")
    gamma: float = arg(0.95, "discount per coordinator decision")
    n_steps: int = arg(128, "PPO rollout length per environment copy")
    batch_size: int = arg(128, "PPO minibatch size")
    n_epochs: int = arg(10, "PPO epochs over each rollout")
    ent_coef: float = arg(0.0, "PPO entropy bonus")
    bc_decisions: int = arg(0, "variant: first imitate the Oracle's assignment on this many "
                            "decisions (behaviour cloning), then PPO; 0 = the paper's recipe")
    bc_epochs: int = _bc_epochs_arg()
    bc_patience: int = _bc_patience_arg()
    bc_eval_episodes: int = _bc_eval_episodes_arg()
    resume: bool = arg(False, "continue an interrupted run from its latest checkpoint")
    progress: bool = arg(True, "show a progress bar")
    stop_after: int | None = arg(None, "stop after this many new steps (testing interruption)",
                                 hidden=True)

    def check(self) -> CoordinatorSettings:
        """Check every rule of these settings.

        Returns:
            The settings themselves, unchanged.

        Raises:
            UsageError: A value breaks a rule; it names the flag and what is allowed.
        """
        check_training_args(self)
        if self.policy not in ("pairwise", "entity", "mlp"):
            raise UsageError(f"--policy {self.policy!r} is not pairwise, entity or mlp")
        check_range("hidden", self.hidden, 1, 4096)
        check_range("blocks", self.blocks, 1, 16)
        check_range("heads", self.heads, 1, 64)
        check_range("n_epochs", self.n_epochs, 1, 100)
        if self.pooling not in ("meanmax", "mean"):
            raise UsageError(f"--pooling {self.pooling!r} is not meanmax or mean")
        if self.policy == "entity" and self.hidden % self.heads:
            raise UsageError(f"--hidden {self.hidden} must be a multiple of --heads {self.heads} "
                             "(each attention head takes hidden / heads of the width)")
        if self.policy == "entity" and self.bc_decisions:
            raise UsageError("--bc-decisions clones the Oracle on one fixed layout; the entity "
                             "policy trains without it for now (drop --bc-decisions)")
        for w in self.net_arch:
            check_range("net_arch", w, 1, 4096)
        check_range("n_steps", self.n_steps, 1, 1_000_000)
        if self.n_steps * self.n_envs < 2:  # SB3's PPO asserts it
            raise UsageError(f"--n-steps {self.n_steps} x --n-envs {self.n_envs} must be at least "
                             "2 (PPO needs two steps per rollout)")
        check_range("batch_size", self.batch_size, 2, self.n_steps * self.n_envs)  # PPO: > 1
        if not 0.0 < self.learning_rate < 1.0 or not 0.0 <= self.gamma <= 1.0 or \
                not 0.0 <= self.ent_coef <= 1.0:
            raise UsageError(f"--learning-rate {self.learning_rate} must be in (0, 1), --gamma "
                             f"{self.gamma} and --ent-coef {self.ent_coef} in [0, 1]")
        check_range("bc_decisions", self.bc_decisions, 0, 10_000_000)
        check_range("bc_epochs", self.bc_epochs, 1, 1000)
        _check_cloning(self)
        _check_workers(self.workers, self.n_envs)
        if self.credit not in ("joint", "per-target"):
            raise UsageError(f"--credit {self.credit!r} is not joint or per-target")
        if self.credit == "per-target" and (self.policy != "pairwise" or self.bc_decisions):
            raise UsageError("--credit per-target needs --policy pairwise and no --bc-decisions")
        if self.mask_range and self.policy != "pairwise":
            raise UsageError("--mask-range needs --policy pairwise")
        return self


@dataclass
class MARLSettings:
    """Train a multi-agent baseline (every camera an agent, shared VDM2C reward)."""

    EXAMPLES: ClassVar[tuple[str, ...]] = (
        "amot-mj train-marl --algo maddpg --preset n6m6 --seed 1",
        "amot-mj train-marl --algo mappo --bc-steps 60000 --run-name mappo_bc_n4m5",
        "amot-mj train-marl --algo mappo --set 'layout={n: [3, 8], m: [3, 10], mounts: either}' "
        "--run-name mappo_generalist")

    algo: str = arg("mappo", "the algorithm", choices=("mappo", "maddpg"))
    preset: str = arg("n4m5", "config preset or YAML path")
    set: list[str] = set_arg()
    run_name: str | None = arg(None, "run folder name (default: <algo>_<preset>)")
    runs_dir: str = arg("runs", "where run folders live", path=True)
    total_steps: int = arg(500_000, "environment control steps (all copies together)")
    n_envs: int = arg(8, "environment copies (in process)")
    hidden: int = arg(64, "hidden layer width")
    policy: str = arg("mlp", "MAPPO's networks: mlp (the paper's, one fixed layout) or entity "
                      "(the generalist: each camera attends over its own targets, a "
                      "pair-attention critic; one set of weights for any layout; every layout "
                      "distribution takes it)", choices=("mlp", "entity"))
    blocks: int | None = arg(None, "entity policy: attention blocks of the actor and the critic "
                             "(default: 1)")
    heads: int | None = arg(None, "entity policy: attention heads, a divisor of --hidden "
                            "(default: 4)")
    critic_blocks: int | None = arg(None, "entity policy: the critic's attention blocks; 0: it "
                                    "pools the pairs' embeddings without attention (default: "
                                    "--blocks)")
    rollout: int | None = arg(None, "MAPPO rollout: control steps per copy between updates "
                              "(default: 100)")
    epochs: int | None = arg(None, "MAPPO PPO epochs over each rollout (default: 5)")
    minibatches: int | None = arg(None, "MAPPO minibatches per epoch (default: 4)")
    lr: float | None = arg(None, "Adam learning rate of MAPPO's actor and critic, or of "
                           "MADDPG's actors (default: 5e-4)")
    critic_lr: float | None = arg(None, "MADDPG critic learning rate (default: 1e-3)")
    gamma: float = arg(0.95, "discount per control step")
    ent_coef: float | None = arg(None, "MAPPO entropy bonus (default: 0.01)")
    explore_eps: float | None = arg(None, "MADDPG chance of a uniform random action while "
                                    "collecting (default: 0.1)")
    tau: float | None = arg(None, "MADDPG target-network rate: the Polyak step of its target "
                            "actors and critic after each update, in (0, 1]; MAPPO has no "
                            "target network (default: 0.01)")
    train_every: int | None = arg(None, "MADDPG update-to-data ratio: vector steps of all the "
                                  "copies between gradient updates; MAPPO updates once per "
                                  "rollout (default: 4)")
    temperature: float | None = arg(None, "MADDPG Gumbel-softmax temperature of the actors' "
                                    "actions, in (0, 100] (default: 1)")
    eval_every: int = arg(50_000, "control steps between best-checkpoint validations (and one "
                          "at the end): best/policy.* holds the best validation VDM2C")
    eval_episodes: int = arg(10, "validation episodes per best-checkpoint validation")
    bc_steps: int = arg(0, "MAPPO + imitation: first clone the scripted policy (pair rule + "
                        "midrange tracker) on this many demonstration control steps, counted in "
                        "--total-steps; 0 = plain MAPPO")
    bc_epochs: int = _bc_epochs_arg()
    bc_patience: int = _bc_patience_arg()
    bc_eval_episodes: int = _bc_eval_episodes_arg()
    seed: int = arg(0, "training seed")
    checkpoint_every: int = arg(50_000, "steps between atomic checkpoints")
    backend: str = arg("native", "native (MultiCameraEnv copies) or warp (MuJoCo Warp worlds; "
                       "MAPPO only; needs the [gpu] extra)", choices=("native", "warp"))
    num_worlds: int | None = arg(None, "worlds of the warp backend (default: --n-envs)")
    device: str = arg("cpu", "warp backend device", choices=("cpu", "cuda"))
    workers: int = arg(0, "processes that step the native copies (0: all in this process; 2 on "
                       "a 2-core machine for one run; the same results either way)")
    batch: bool = arg(True, "step the in-process native copies as one batch (the same numbers "
                      "as one by one, faster); --no-batch: one by one")
    resume: bool = arg(False, "continue an interrupted run from its latest checkpoint")
    progress: bool = arg(True, "show a progress bar")
    stop_after: int | None = arg(None, "stop after this many new steps (testing interruption)",
                                 hidden=True)

    @property
    def copies(self) -> int:
        """The environment copies the run steps: ``num_worlds`` (warp), else ``n_envs``."""
        return self.n_envs if self.num_worlds is None else self.num_worlds

    def check(self) -> MARLSettings:
        """Check every rule of these settings that needs no config (the trainer checks the
        preset's occluders against the backend).

        Returns:
            The settings themselves, unchanged.

        Raises:
            UsageError: A value breaks a rule; it names the flag and what is allowed.
        """
        if self.algo not in ("mappo", "maddpg"):
            raise UsageError(f"--algo {self.algo!r} is not mappo or maddpg")
        check_training_args(self)
        check_range("hidden", self.hidden, 1, 4096)
        for name in ("lr", "critic_lr"):
            value = getattr(self, name)
            if value is not None and not (isinstance(value, float) and 0.0 < value < 1.0):
                raise UsageError(f"--{name.replace('_', '-')} {value!r} must be in (0, 1)")
        if self.backend not in ("native", "warp"):
            raise UsageError(f"--backend {self.backend!r} is not native or warp")
        if self.backend == "warp" and self.algo != "mappo":
            raise UsageError("--backend warp runs MAPPO only (MADDPG's replay loop stays native)")
        if self.num_worlds is not None:
            if self.backend != "warp":
                raise UsageError("--num-worlds needs --backend warp")
            check_range("num_worlds", self.num_worlds, 1, 1_000_000)
        _check_workers(self.workers, self.copies)
        if self.workers and self.backend != "native":
            raise UsageError("--workers steps native copies; the warp backend batches its worlds")
        if self.critic_lr is not None and self.algo != "maddpg":
            raise UsageError("--critic-lr is a MADDPG setting (MAPPO's --lr covers its critic)")
        if self.ent_coef is not None and (self.algo != "mappo" or not 0.0 <= self.ent_coef < 1.0):
            raise UsageError(f"--ent-coef {self.ent_coef!r} is a MAPPO setting in [0, 1)")
        if self.explore_eps is not None and (self.algo != "maddpg" or
                                             not 0.0 <= self.explore_eps < 1.0):
            raise UsageError(f"--explore-eps {self.explore_eps!r} is a MADDPG setting in [0, 1)")
        check_maddpg_knobs(self)
        if not (isinstance(self.gamma, float) and 0.0 < self.gamma < 1.0):
            raise UsageError(f"--gamma {self.gamma!r} must be in (0, 1)")
        check_range("eval_episodes", self.eval_episodes, 1, 1000)
        check_range("bc_epochs", self.bc_epochs, 1, 10_000)
        _check_cloning(self)
        if self.bc_steps and (self.algo != "mappo" or self.backend != "native"):
            raise UsageError("--bc-steps clones the scripted policy into MAPPO (native backend) "
                             "only")
        check_range("bc_steps", self.bc_steps, 0, max(self.total_steps - 1, 0))
        if self.policy not in ("mlp", "entity"):
            raise UsageError(f"--policy {self.policy!r} is not mlp or entity")
        check_mappo_knobs(self)
        if self.policy == "entity":
            check_entity(self)
        return self


SETTINGS = {"train_executor": ExecutorSettings, "train_coordinator": CoordinatorSettings,
            "train_marl": MARLSettings}


def _check_cloning(s) -> None:
    """The stopping rule's and the before-RL report's settings, the same for every cloner."""
    check_range("bc_patience", s.bc_patience, 1, 1000)
    check_range("bc_eval_episodes", s.bc_eval_episodes, 0, 1000)


def _check_workers(workers: int, n_envs: int) -> None:
    if not 0 <= workers <= n_envs:
        raise UsageError(f"--workers {workers} must be in 0..--n-envs ({n_envs})")
