# The Table I / Fig. 5 sweep of issue 9: 5 presets x 3 learned methods x 3 training seeds, with
# the same environment control steps for every learned method on a preset (the hierarchy's
# executor steps counted in full). Sized for about 3.5 h on a 2-core machine (estimate from
# measured rates: executors ~2400 steps/s, coordinator ~150 decisions/s, MAPPO ~2000 and MADDPG
# ~1000 control steps/s per core). STATUS: planned, not yet run; the shipped policies still come
# from scripts/train_all.sh (see README).
name: table1
presets: [n4m5, n4m6, n4m7, n6m5, n6m6]
seeds: [0, 1, 2]
executors:
  k: [1, 2, 3, 4, 5, 6, 7]
  total_steps: 100000          # per k; SB3 rounds to 100,352 (49 rollouts of 8 x 256)
  args: {targets: coverable, n_envs: 8, eval_every: 25000, checkpoint_every: 20000}
methods:
  hrl:
    total_steps: 30000         # coordinator decisions -> 30,720 x 5 control steps
    args: {learning_rate: 0.001, n_envs: 8, batch_size: 256, gamma: 0.9, row_context: true,
           eval_every: 5000, checkpoint_every: 5000}
  hrl_bc:                      # variant: imitate the Oracle's assignment, then PPO; same budget
    total_steps: 20000         # 10,000 demonstration + 20,480 PPO decisions
    args: {bc_decisions: 10000, bc_epochs: 30, learning_rate: 0.001, n_envs: 8, batch_size: 256,
           gamma: 0.9, row_context: true, eval_every: 5000, checkpoint_every: 5000}
  mappo:
    total_steps: match         # 7 x 100,352 + 30,720 x 5 = 856,064 control steps
    args: {n_envs: 8}
  maddpg:
    total_steps: match
    args: {n_envs: 8}
evaluate: {episodes: 50, val_episodes: 10}
