# The Table I / Fig. 5 sweep of issue 9: 5 presets x 4 learned methods (the paper's hierarchy,
# the imitation variant, MAPPO, MADDPG) x 3 training seeds, after the same hyperparameter search
# for every learned method, and with the same environment control steps for every learned method
# on a preset (the hierarchy's executor steps, demonstrations included, counted in full).
#
# Budget per preset: executors 7 x (20,000 demonstration + 30,720 PPO) = 355,040 control steps
# (trained once per seed, shared by the presets, counted in full for each), plus the coordinator's
# 60,416 decisions x 5 = 302,080: 657,120 control steps, which MAPPO and MADDPG get too (`match`).
# The variant hrl_bc spends 10,000 decisions on demonstrations and 50,176 on PPO (300,880 steps).
# The executors clone the midrange tracker before PPO (`bc_centre: midrange`, session 5; sessions
# 3-4 cloned the mean tracker). Wall time on the 2-core machine: see README ("Sweeps on Ray").
name: table1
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
