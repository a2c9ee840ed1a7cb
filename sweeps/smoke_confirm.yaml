# A tiny sweep for the tests of the search and its confirmation: 2 presets x 2 learned methods
# (the hierarchy and MADDPG) x 1 training seed, after a random search of 3 trials per method on
# both presets x 2 training seeds (each trial half its method's budget, its score the mean of its
# 4 runs), whose 2 best trials per method train again at the full budget on n4m5 with seed 0; the
# best of those is the choice. `python scripts/sweep.py sweeps/smoke_confirm.yaml --runs /tmp/runs
# --results /tmp/res`
name: smoke_confirm
presets: [n4m5, n6m5]
seeds: [0]
executors:
  k: [1, 2]
  total_steps: 128
  args: {n_envs: 1, net_arch: [8], episode_steps: 40, eval_episodes: 1, eval_every: 128,
         checkpoint_every: 64, targets: coverable}
methods:
  hrl:
    total_steps: 64      # coordinator decisions (x coordinator_period control steps)
    args: {n_envs: 1, n_steps: 32, batch_size: 32, checkpoint_every: 32}
  maddpg:
    total_steps: match   # exactly the hierarchy's control steps
    args: {n_envs: 2, hidden: 8, checkpoint_every: 200}
validation: {every: 200, episodes: 1}
search:
  presets: [n4m5, n6m5]
  seeds: [0, 1]
  fraction: 0.5
  trials: 3
  confirm: {top: 2, preset: n4m5, seed: 0}
  sampler_seed: 0
  val_episodes: 1
  space:
    hrl: {learning_rate: [log, 1.0e-4, 3.0e-3], gamma: [horizon, 0.9, 0.99, 5],
          hidden: [choice, 8, 16]}
    maddpg: {lr: [log, 1.0e-4, 3.0e-3], gamma: [horizon, 0.9, 0.99, 1],
             hidden: [choice, 8, 16], tau: [log, 0.002, 0.05], train_every: [choice, 1, 2, 4, 8]}
evaluate: {episodes: 1, val_episodes: 1, episode_steps: 20}
