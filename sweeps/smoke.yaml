# A tiny sweep for the tests and a first look: 2 presets x 3 methods x 2 training seeds, a few
# hundred steps each, after a random search of 2 trials per searched method on n4m5 (each trial
# half its method's budget). `python scripts/sweep.py sweeps/smoke.yaml --runs /tmp/runs --results /tmp/res`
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
    args: {n_envs: 1, n_steps: 32, batch_size: 32, checkpoint_every: 32}
  mappo:
    total_steps: match   # exactly the hierarchy's control steps
    args: {n_envs: 2, hidden: 8, checkpoint_every: 200}
  mappo_bc:
    total_steps: match   # the same, its demonstrations counted
    args: {n_envs: 2, hidden: 8, checkpoint_every: 200, bc_steps: 100, bc_epochs: 2,
           bc_eval_episodes: 1}
validation: {every: 200, episodes: 1}   # every method's best checkpoint, the same cadence
search:
  presets: [n4m5]
  fraction: 0.5
  trials: 2
  sampler_seed: 0
  val_episodes: 1
  space:
    hrl: {learning_rate: [log, 1.0e-4, 3.0e-3], gamma: [horizon, 0.9, 0.99, 5],
          ent_coef: [log, 1.0e-5, 1.0e-2], hidden: [choice, 8, 16]}
    mappo: {lr: [log, 1.0e-4, 3.0e-3], gamma: [horizon, 0.9, 0.99, 1],
            ent_coef: [log, 1.0e-4, 1.0e-1], hidden: [choice, 8, 16]}
evaluate: {episodes: 2, val_episodes: 1, episode_steps: 20}
