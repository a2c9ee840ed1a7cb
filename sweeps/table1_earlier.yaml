# The earlier Table I sweep (superseded by sweeps/table1.yaml, which adds parity, 5 seeds and the
# test split): 5 presets x 4 learned methods (the hierarchy, its imitation variant, MAPPO, MADDPG)
# x 3 training seeds, after a search of 3 listed trials per method on n4m6, with the same
# environment control steps for every learned method on a preset (657,120: the executors'
# 7 x (20,000 demonstration + 30,720 PPO) steps plus the coordinator's 60,416 decisions x 5).
# The executors clone the midrange tracker before PPO. Its results are results/table1_earlier/
# (development evaluation split) and it made the policies shipped in assets/policies.
name: table1_earlier
presets: [n4m5, n4m6, n4m7, n6m5, n6m6]
seeds: [0, 1, 2]
executors:
  k: [1, 2, 3, 4, 5, 6, 7]
  total_steps: 30000          # PPO steps per k; SB3 rounds to 30,720 (15 rollouts of 8 x 256)
  args: {targets: coverable, bc_steps: 20000, bc_epochs: 100, bc_centre: midrange, n_envs: 8,
         eval_every: 10000, eval_episodes: 20, checkpoint_every: 10000}
methods:
  hrl:                          # Ours (HRL): executors, then a coordinator trained by PPO
    total_steps: 60000          # decisions -> 60,416 (59 rollouts of 8 x 128) x 5 control steps
    args: {n_envs: 8, batch_size: 256, gamma: 0.9, row_context: true, eval_every: 5000,
           checkpoint_every: 5000}
  hrl_bc:                       # variant: imitate the Oracle's assignment, then PPO; same budget
    total_steps: 50000          # 10,000 demonstration + 50,176 PPO decisions
    args: {bc_decisions: 10000, bc_epochs: 30, n_envs: 8, batch_size: 256, gamma: 0.9,
           row_context: true, eval_every: 5000, checkpoint_every: 5000}
  mappo:
    total_steps: match
    args: {n_envs: 8}
  maddpg:
    total_steps: match
    args: {n_envs: 8}
search:                         # the same effort for each learned method: 3 trials of 153,600
  presets: [n4m6]               # control steps on n4m6, training seed 0, 10 validation episodes;
  seed: 0                       # the learning rate at 1/2, 1 and 2 times each method's default
  env_steps: 150000             # (the hierarchy's trials also choose its credit assignment)
  val_episodes: 10
  trials:
    hrl: [{learning_rate: 0.001, credit: joint}, {learning_rate: 0.0005, credit: per-target},
          {learning_rate: 0.001, credit: per-target}]
    mappo: [{lr: 0.00025}, {lr: 0.0005}, {lr: 0.001}]
    maddpg: [{lr: 0.00025, critic_lr: 0.0005}, {lr: 0.0005, critic_lr: 0.001},
             {lr: 0.001, critic_lr: 0.002}]
evaluate: {episodes: 50, val_episodes: 10}
