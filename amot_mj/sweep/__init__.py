"""Sweeps: every training of a comparison, from one YAML file, on Ray (local or a cluster).

A sweep file names the presets, the training seeds, the executor phase (shared by every preset
of a seed) and the methods with their budgets and arguments:

```yaml
name: smoke
presets: [n4m5, n6m5]
seeds: [0, 1]
executors: {k: [1, 2], total_steps: 256, args: {n_envs: 2, net_arch: [16]}}
methods:                                            # the learned methods
  hrl:   {total_steps: 64, args: {n_envs: 2}}        # coordinator decisions
  mappo: {total_steps: match, args: {n_envs: 2}}      # the hierarchy's control steps
evaluate: {episodes: 2}
```

Each training is a `Job`: a trainer (executor, coordinator or marl) and its settings dataclass
(`amot_mj.train.settings`), built from the sweep file's ``args`` and checked as the command line
checks them; a Ray task runs it in its own process (`amot_mj.trainers`,
`amot_mj.cluster.train_task`), in ``<runs>/<name>/seed<s>/...``. A training whose
``summary.json`` records its full budget is skipped (nothing is retrained, no checkpoint
rewritten); one whose folder exists without it was interrupted and resumes. ``total_steps: match`` gives a baseline exactly the
hierarchy's environment control steps (its executors' steps counted in full, demonstrations
included, plus its coordinator's decisions times ``coordinator_period``). With a storage URI
(`amot_mj.cluster.Runs`, ``--storage``) the same layout lives there, and each task trains in
node-local scratch and uploads (`amot_mj.storage`).

`load_sweep` checks the whole file before anything runs and returns it typed (`SweepSpec`):
names that become folders are plain names (`amot_mj.paths`), seeds, ``k`` and budgets are
integers in range, every ``args`` key is a setting of its trainer that the sweep does not set
itself, with a value of that setting's type (never a flag), and every training's settings pass
their ``check()``.

``mappo_bc`` (MAPPO + imitation) clones the ``scripted`` policy first; its ``bc_steps`` default to
the hierarchy's executors' demonstration steps (every k's ``bc_steps``), counted in its budget.

An optional ``protocol`` (1, 2 or 3, default 1: `amot_mj.sweep.protocol`) sets which seed
stream makes each choice and which test split the frozen sweep reads: 2 chooses checkpoints on at
least 30 validation episodes per check, trials and the seed to ship on the selection seeds, and
reads ``test2``; 3 does the same and reads ``test3`` (the generalists' table over layouts).

An optional ``validation`` section sets how every learned method keeps its best checkpoint: an
evaluation on the first ``episodes`` validation seeds every ``every`` environment control steps
(the coordinators every ``every / coordinator_period`` decisions), the same for all:

```yaml
validation: {every: 50000, episodes: 10}
```

An optional ``search`` section gives every learned method the same hyperparameter search: the
same number of trials, each with the same ``fraction`` of its method's main budget (counted as
the main run is: a hierarchy trial trains its own executors at that fraction, one set per search
seed, shared by the hierarchy's trials, and counts their steps), trained on every search preset
with every search seed and scored on the selection stream only (protocol 1: validation seeds;
`amot_mj.sweep.protocol`). Random search: trial t of every method maps the same uniform draws
(``sampler_seed``, t) through that method's ranges, in the order the ranges are listed (so the
i-th range of each method plays the same role: learning rate, discount, exploration, width):

```yaml
search:
  presets: [n4m6, n6m6]  # where the trials run (default: every preset of the sweep)
  seeds: [0, 1]          # their training seeds (or `seed: 0`, one; default 0)
  fraction: 0.25         # of each method's main budget
  trials: 8
  sampler_seed: 0
  val_episodes: 30       # scoring episodes per run (default: the protocol's, 10 or 30)
  confirm: {top: 3, preset: n4m6, seed: 0}   # optional: the best trials at the full budget
  space:                 # name: [log, lo, hi] | [uniform, lo, hi] | [choice, a, b, ...]
    hrl:    {learning_rate: [log, 5.0e-5, 5.0e-3], gamma: [horizon, 0.9, 0.995, 5], ...}
    mappo:  {lr: [log, 5.0e-5, 5.0e-3], gamma: [horizon, 0.9, 0.995, 1], ...}
    maddpg: {lr: [log, ...], critic_lr: [times, lr, 2], tau: [log, 0.002, 0.05], ...}
```

``[horizon, lo, hi, k]`` draws a per-control-step discount in [lo, hi] (uniform in log(1 - gamma))
and gives its k-th power (k = coordinator_period for a per-decision discount); ``[times, name,
f]`` is f times another drawn value and draws nothing. An older form lists the trials by hand
(``env_steps`` and ``trials: {method: [args, ...]}``).

A trial's score is the mean VDM2C of its (preset, seed) runs on ``val_episodes`` episodes each.
Without ``confirm``, the best trial of each method (ties to the earlier trial) on each search
preset (its mean over the seeds there) sets that method's arguments for that preset; with one
search preset, for every preset. With ``confirm: {top, preset, seed}`` (``preset`` defaults to
the first search preset, ``seed`` to the first search seed), each method's ``top`` best trials
train again at the method's full budget on that preset and seed, exactly as its main run there
would (`amot_mj.sweep.trials.confirm_jobs`, after the search is scored), and the best of them on
the same episodes (ties to the better-ranked) sets the method's arguments for every preset. The
variants take their base method's choice: ``hrl_bc`` that of ``hrl``, ``mappo_bc`` that of
``mappo``. Every run's score, the ranking (``ranking.json``, written before the confirmation
trains), the confirmed trials' full-budget scores and the choice are written to
``<results>/search/``; the main trainings start once the choice is known.

A search that gives ``seeds`` or ``confirm`` keys each trial's run folder and score by its
training seed and budget (``search/<method>_<preset>_s<seed>_f<fraction>_t<trial>``, the
confirmations ``search/confirm/<method>_<preset>_s<seed>_t<trial>``), so a trial run under
another preset, seed or fraction never matches; the earlier form (one ``seed``, no ``confirm``)
keeps its folders (``search/<method>_<preset>_t<trial>``). A trial folder on hand whose
``config.json`` records another preset, seed or trial argument than its job gives is refused
before anything trains (`check_reuse`), and a record under ``<results>/search/`` made for other
trials or rules (presets, seeds, budget, scoring episodes and split, confirmation) is refused
when it is read.
"""

from amot_mj.sweep.choice import choose, rank, read_choice, read_ranking
from amot_mj.sweep.jobs import (
    Job,
    demonstration_steps,
    executor_jobs,
    job_state,
    make_settings,
    plan,
)
from amot_mj.sweep.load import load_sweep
from amot_mj.sweep.manifest import write_manifest
from amot_mj.sweep.runner import run_sweep
from amot_mj.sweep.schema import (
    BASE,
    COUNTS,
    DISTRIBUTIONS,
    MAX_EPISODES,
    MAX_TRIALS,
    METHODS,
    RESERVED,
    RUN_CONTROL,
    SEARCH_KEYS,
    SWEEP_KEYS,
    TRAINER,
    EvaluateSpec,
    ExecutorSpec,
    MethodSpec,
    SweepSpec,
    ValidationSpec,
    check_trainer_args,
)
from amot_mj.sweep.search_spec import confirm_of, draw_trials, search_seeds
from amot_mj.sweep.trials import check_reuse, confirm_jobs, search_jobs

__all__ = ["BASE", "COUNTS", "DISTRIBUTIONS", "MAX_EPISODES", "MAX_TRIALS", "METHODS", "RESERVED",
           "RUN_CONTROL", "SEARCH_KEYS", "SWEEP_KEYS", "TRAINER", "EvaluateSpec", "ExecutorSpec",
           "Job", "MethodSpec", "SweepSpec", "ValidationSpec", "check_reuse", "check_trainer_args",
           "choose", "confirm_jobs", "confirm_of", "demonstration_steps", "draw_trials",
           "executor_jobs", "job_state", "load_sweep", "make_settings", "plan", "rank",
           "read_choice", "read_ranking", "run_sweep", "search_jobs", "search_seeds",
           "write_manifest"]
