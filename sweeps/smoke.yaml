# A tiny sweep for the tests and a first look: 2 presets x 2 methods x 2 training seeds, a few
# hundred steps each, after a search of 2 trials per method on n4m5. `python scripts/sweep.py sweeps/smoke.yaml --runs /tmp/runs --results /tmp/res`
name: smoke
presets: [n4m5, n6m5]
seeds: [0, 1]
executors:
  k: [1, 2]
  total_steps: 128
  args: {n_envs: 1, net_arch: [8], episode_steps: 40, eval_episodes: 1, eval_every: 128,
         checkpoint_every: 64, targets: coverable}
methods:
  hrl:
    total_steps: 64      # coordinator decisions (x coordinator_period control steps)
    args: {n_envs: 1, n_steps: 32, batch_size: 32, eval_episodes: 1, eval_every: 64,
           checkpoint_every: 32}
  mappo:
    total_steps: match   # exactly the hierarchy's control steps
    args: {n_envs: 2, hidden: 8, checkpoint_every: 200}
search:                # the same search effort for each learned method: 2 trials of 1,200 steps
  presets: [n4m5]
  env_steps: 1200
  val_episodes: 1
  trials:
    hrl: [{learning_rate: 0.0003}, {learning_rate: 0.001}]
    mappo: [{lr: 0.0005}, {lr: 0.001}]
evaluate: {episodes: 2, val_episodes: 1, episode_steps: 20}
