# The occluder presets (n4m5-occ, n6m6-occ), trained and compared as the earlier Table I sweep
# compared the paper's presets: the same methods, budgets (657,120 control steps per learned
# method and preset), executor recipe (clones of the midrange tracker, then PPO), a search of 3
# listed trials per method on n4m5-occ, and 3 training seeds. Executors are trained in the open
# arena and shared by every preset; copying a finished sweep's executor runs into
# runs/occluders/seed<s>/executors makes this sweep skip them as finished (without the copy it
# retrains them, about 12 minutes). This sweep made the shipped occluder policies and
# results/occluders/.
name: occluders
presets: [n4m5-occ, n6m6-occ]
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
  presets: [n4m5-occ]           # control steps on n4m5-occ, training seed 0, 10 validation episodes;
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
