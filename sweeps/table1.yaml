# The Table I / Fig. 5 sweep under parity: 5 presets x 5 learned methods (the paper's hierarchy,
# its imitation variant, MAPPO, MAPPO + imitation, MADDPG) x 5 training seeds, after the same
# random search for every searched method, with the same environment control steps for every
# learned method on a preset (the hierarchy's executor steps, demonstrations included, counted
# in full), and every learned method's best validation checkpoint kept the same way.
#
# Budget per preset: executors 7 x (20,000 demonstration + 30,720 PPO) = 355,040 control steps
# (trained once per seed, shared by the presets, counted in full for each), plus the coordinator's
# 60,416 decisions x 5 = 302,080: 657,120 control steps, which MAPPO, MAPPO + imitation and
# MADDPG get too (`match`). MAPPO + imitation spends 140,000 of them (the executors' 7 x 20,000
# demonstration steps) on demonstrations of the scripted policy. The variant hrl_bc spends 10,000
# decisions on demonstrations and 50,176 on PPO (300,880 steps).
#
# The protocol is frozen once this file is committed: the report writes its sha256 and the code's
# commit into results/table1/protocol.json before it first evaluates the test split, and refuses
# to evaluate that split again under another file.
name: table1
presets: [n4m5, n4m6, n4m7, n6m5, n6m6]
seeds: [0, 1, 2, 3, 4]
executors:
  k: [1, 2, 3, 4, 5, 6, 7]
  total_steps: 30000          # PPO steps per k; SB3 rounds to 30,720 (15 rollouts of 8 x 256)
  args: {targets: coverable, bc_steps: 20000, bc_epochs: 100, bc_centre: midrange, n_envs: 8,
         eval_every: 10000, eval_episodes: 20, checkpoint_every: 10000}
methods:
  hrl:                          # Ours (HRL): executors, then a coordinator trained by PPO
    total_steps: 60000          # decisions -> 60,416 (59 rollouts of 8 x 128) x 5 control steps
    args: {n_envs: 8, batch_size: 256, row_context: true, checkpoint_every: 5000}
  hrl_bc:                       # variant: imitate the Oracle's assignment, then PPO; same budget
    total_steps: 50000          # 10,000 demonstration + 50,176 PPO decisions
    args: {bc_decisions: 10000, bc_epochs: 30, n_envs: 8, batch_size: 256, row_context: true,
           checkpoint_every: 5000}
  mappo:
    total_steps: match
    args: {n_envs: 8}
  mappo_bc:                     # variant: clone the scripted policy (140,000 steps), then PPO
    total_steps: match
    args: {n_envs: 8, bc_epochs: 20}
  maddpg:
    total_steps: match
    args: {n_envs: 8}
validation: {every: 50000, episodes: 10}  # best checkpoint: every 50,000 control steps, 10 episodes
search:                         # random search, 8 trials per method, each a quarter of its
  presets: [n4m6]               # method's budget (the hierarchy's trials over their own
  seed: 0                       # quarter-budget executors), training seed 0, scored on 10
  fraction: 0.25                # validation episodes; the variants take their base's choice
  trials: 8
  sampler_seed: 0
  val_episodes: 10
  space:                        # the same roles in the same order: lr, discount, exploration, width
                                # (width capped at 128: the 14 core-hour budget of the sweep). A
                                # first round over lr [5e-5, 5e-3] and width {32, 64, 128} chose
                                # MAPPO's lr at the range's bottom and the hierarchy's smallest
                                # width, so both ranges were widened for every method (its trials:
                                # results/table1/search_round1/)
    hrl: {learning_rate: [log, 5.0e-6, 5.0e-3], gamma: [horizon, 0.9, 0.995, 5],
          ent_coef: [log, 1.0e-5, 1.0e-2], hidden: [choice, 16, 32, 64, 128]}
    mappo: {lr: [log, 5.0e-6, 5.0e-3], gamma: [horizon, 0.9, 0.995, 1],
            ent_coef: [log, 1.0e-4, 1.0e-1], hidden: [choice, 16, 32, 64, 128]}
    maddpg: {lr: [log, 5.0e-6, 5.0e-3], critic_lr: [times, lr, 2], gamma: [horizon, 0.9, 0.995, 1],
             explore_eps: [log, 0.01, 0.5], hidden: [choice, 16, 32, 64, 128]}
evaluate: {episodes: 50, val_episodes: 10}
