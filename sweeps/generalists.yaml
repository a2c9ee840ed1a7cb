# The generalists' comparison: one policy for any layout. Ours (HRL) with the layout-free
# coordinator, MAPPO and MAPPO + imitation with the layout-free actor and critic, each trained over
# the training layouts (n 3-8, m 3-10, perimeter or random mounts, a new layout at every reset;
# the held-out (n, m) are never drawn), 5 training seeds. The report reads the test split test3
# once, after the freeze, for one table: the five presets, the six held-out layouts zero-shot, and
# n6m6 with one camera failing at a uniformly drawn step; its rows are the generalists, Table I
# v2's specialists on the columns of their own layout (evaluated here on the same test3 episodes,
# so every comparison is paired), Scripted, Greedy, the Oracle and the fixed cameras.
#
# Budget: every generalist gets the five specialists' budget together, 5 x 657,120 = 3,285,600
# control steps per training seed, demonstrations counted:
#   hrl       executors k 1..10 x (20,000 demonstration + 30,720 PPO)   507,200
#             + 555,008 decisions (542 rollouts of 8 x 128) x 5       2,775,040   = 3,282,240
#   mappo     'match': the hierarchy's 3,282,240
#   mappo_bc  'match', its 70,000 demonstrations counted in it
# Executors up to k = 10: the training layouts have up to 10 targets.
#
# Settings: the fast ones measured in docs/training.md ("Planning the generalists' sweep"): the
# coordinator at width 32, 1 attention block, 4 PPO epochs (run gen_e); MAPPO at width 32, 2 PPO
# epochs, 4 minibatches, 16 copies and a critic that pools the pairs with no attention (run
# mappo_fast, within 1 point of the MAPPO specialist on every preset at a tenth of the budget).
#
# Search (narrower than Table I v2's, so that the whole comparison fits its 24 core-hour cap; the
# same for both searched methods, MAPPO + imitation takes MAPPO's choice): 4 random trials per
# method, each one run over the training layouts with training seed 0 at a tenth of its budget,
# scored on 30 selection episodes over the training layouts; the best trial is the choice (no
# confirmation phase: Table I v2's 3 confirmations at the full budget would cost about 6
# core-hours here). Width and depth are fixed at the fast settings (their cost is the cap's).
#
# Core-hours, from the development runs' recorded times (docs/training.md and docs/ablations.md;
# each ran with three processes on the two cores, so an upper bound on one core's cost):
# executors 5 x 10 x about 96 s (Table I v2's, k 1..7) = 1.3; hrl 5 x 533 s x 9.2 (gen_e, a tenth
# of the decisions) = 6.8; mappo 5 x 523 s x 10 (mappo_fast) = 7.3; mappo_bc 5 x (7.3 / 5 + 0.35
# for its demonstrations and cloning, mappo_bc_fast) = 9.0; search 4 x 0.1 x (1.4 + 1.45) + its
# executors 0.2 = 1.3: at most about 26, and about 17-18 at one free core per training (a sweep's
# two workers on two cores), under the cap of 24. results/generalists/timing.json records each
# phase as it ran; a total above 24 is reported as missing the cap.
#
# Run it through resume across sittings, from a worktree at a fixed commit:
#   amot-mj sweep sweeps/generalists.yaml --storage results/runs --scratch /tmp/amot-scratch
# (the specialists' rows read results/runs/table1_v2, Table I v2's run folders).
name: generalists
protocol: 3
presets: [train-layouts]
seeds: [0, 1, 2, 3, 4]
executors:
  k: [1, 2, 3, 4, 5, 6, 7, 8, 9, 10]
  total_steps: 30000          # PPO steps per k; SB3 rounds to 30,720 (15 rollouts of 8 x 256)
  args: {targets: coverable, bc_steps: 20000, bc_centre: midrange, n_envs: 8,
         eval_every: 10000, checkpoint_every: 10000}   # 30 validation episodes per check
methods:
  hrl:                          # Ours (HRL), generalist: the layout-free coordinator
    total_steps: 555000         # decisions -> 555,008 (542 rollouts of 8 x 128) x 5 control steps
    args: {policy: entity, hidden: 32, blocks: 1, heads: 4, n_epochs: 4, n_envs: 8,
           n_steps: 128, batch_size: 256, checkpoint_every: 20000}
  mappo:                        # MAPPO, generalist
    total_steps: match
    args: {hidden: 32, blocks: 1, heads: 4, critic_blocks: 0, epochs: 2, minibatches: 4,
           n_envs: 16, checkpoint_every: 100000}
  mappo_bc:                     # MAPPO + imitation, generalist: clone the scripted rule first
    total_steps: match
    args: {hidden: 32, blocks: 1, heads: 4, critic_blocks: 0, epochs: 2, minibatches: 4,
           n_envs: 16, checkpoint_every: 100000, bc_steps: 70000}
validation: {every: 250000, episodes: 30}  # best checkpoint, on the training layouts
search:
  presets: [train-layouts]
  seeds: [0]
  fraction: 0.1
  trials: 4
  sampler_seed: 0
  val_episodes: 30
  space:                        # the same roles for both: learning rate, discount, exploration
    hrl: {learning_rate: [log, 1.0e-4, 3.0e-3], gamma: [horizon, 0.9, 0.995, 5],
          ent_coef: [log, 1.0e-5, 1.0e-2]}
    mappo: {lr: [log, 1.0e-4, 3.0e-3], gamma: [horizon, 0.9, 0.995, 1],
            ent_coef: [log, 1.0e-4, 1.0e-1]}
evaluate: {episodes: 50, val_episodes: 30}
table:
  columns:
    - n4m5
    - n4m6
    - n4m7
    - n6m5
    - n6m6
    - n5m6
    - n5m6-random
    - n8m10
    - n8m10-random
    - n3m4
    - n3m4-random
    - {name: n6m6-failure, layout: n6m6, set: {camera_failures: 1}}
  specialists:
    sweep: table1_v2
    presets: [n4m5, n4m6, n4m7, n6m5, n6m6]
    methods: [hrl, hrl_bc, mappo, mappo_bc, maddpg]
