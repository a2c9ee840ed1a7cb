# The occluder presets of issue 10 (n4m5-occ, n6m6-occ), trained and compared exactly as
# sweeps/table1.yaml compares the paper's presets: the same methods, budgets (657,120 control
# steps per learned method and preset), executor recipe, search (3 trials per method, here on
# n4m5-occ) and 3 training seeds. The executor section is table1's, seed for seed (executors are
# trained in the open arena, shared by every preset; since session 5 they clone the midrange
# tracker), so its runs are the same weights: `for s in 0 1 2; do mkdir -p runs/occluders/seed$s;
# cp -a runs/table1/seed$s/executors runs/occluders/seed$s/; done` makes the sweep skip them as
# finished; without the copy it retrains them (about 12 minutes).
# STATUS: sessions 4-5. Session 5 trained the hierarchy's part again over table1's session-5
# executors (the MAPPO / MADDPG runs and trials of session 4 unchanged).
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
