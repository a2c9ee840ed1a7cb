# Table I v2: the Table I sweep (sweeps/table1.yaml: the same 5 presets, 5 learned methods, 5
# training seeds and budgets) under protocol 2, after a wider search that every searched method
# gets alike. Checkpoints are chosen on 30 validation episodes per check (the executors' checks
# too); trials, the confirmed trials and the seed to ship on 30 episodes of the selection stream;
# the frozen sweep reads the test split test2 once.
#
# Search: 6 random trials per searched method (Ours (HRL), MAPPO, MADDPG; the variants take their
# base's choice), each at a quarter of its method's budget on n4m6 and n6m6 with training seeds 0
# and 1; a trial's score is the mean of its 4 runs' selection scores. Each method's 3 best trials
# then train at the full budget on n4m6 with seed 0, and the best of those on the selection stream
# is the choice. MADDPG's space adds the target-network rate (tau) and the update-to-data ratio
# (train_every in {2, 4, 8}, vector steps of the 8 copies between gradient updates), the two
# factors besides the learning rate that moved it on the development split (docs/ablations.md,
# "MADDPG: what holds it back"; train_every 1 scored 72.12 there against the baseline's 72.84 at
# 2.9x its time). Ours and MAPPO have no target network and no replay ratio (on-policy PPO: a
# fixed number of epochs over each rollout), so their spaces are Table I's. Every cloner runs the
# stopping rule to convergence (bc_epochs left at its default maximum, docs/training.md).
#
# Cost in environment control steps as trained (each seed's executors once, demonstrations in):
#   main (as Table I)  executors 5 seeds x 7 x (20,000 + 30,720)                  1,775,200
#                      hrl 25 x 302,080 + hrl_bc 25 x 300,880                    15,074,000
#                      mappo, mappo_bc, maddpg 3 x 25 x 657,120                  49,284,000
#                                                                       main     66,133,200
#   search (x 0.25)    executors 2 seeds x 7 x (5,000 + 8,192)                      184,688
#                      hrl 24 trials (6 x 2 presets x 2 seeds) x 15,360 x 5       1,843,200
#                      mappo, maddpg 2 x 24 x 169,144                             8,118,912
#                                                                       search   10,146,800
#   confirmation       hrl 3 x 302,080 (over seed 0's main executors)               906,240
#                      mappo, maddpg 2 x 3 x 657,120                              3,942,720
#                                                                 confirmation    4,848,960
#   all: 81,128,960, 1.17 x Table I's 69,546,248 (its search: 3,413,048)
#
# In core-hours, estimated from the times Table I recorded (results/table1/manifest.json, two
# trainings at a time on two cores), good to perhaps 30%:
#   main: 14.15 as recorded; + 2.86 for 30 validation episodes per check rather than 10, - 2.6
#     for a check every 100,000 steps rather than 50,000 (checks of a MARL run 14 -> 7, of a
#     coordinator 7 -> 4); + about 2.0 for cloning to convergence (n4m5, 2026-12-21: MAPPO +
#     imitation's cloning 282 s against 107 s, the coordinator's 168 s against 57 s, over 25 runs
#     each)                                                                     = 16.4
#   search: 6 trials rather than 8 on 4 (preset, seed) runs each, n6m6's slower runs and
#     MADDPG's train_every over {2, 4, 8}                                       =  3.8
#   confirmation: 3 x (168 + 255 + 860 s), Table I's n4m6 runs, with train_every and 30-episode
#     checks                                                                    =  1.3
#   training: about 21.5 core-hours, about 1.5 over the 20 core-hour cap at Table I's trainer
#   speed; the evaluation adds about 0.3 for the trials' scores and 2.3 for the report. The main
#   MADDPG runs cost up to 1.6x Table I's if its choice has train_every 2. Within the cap it needs
#   faster trainers, or each method's chosen confirmation taken as its main run on n4m6 with seed
#   0 (the same settings, budget and seed; the sweep does not do this yet: -0.5).
# Run it through resume across sittings: `amot-mj sweep sweeps/table1_v2.yaml --storage
# results/runs --scratch /tmp/amot-scratch`; results/table1_v2/timing.json states each phase.
name: table1_v2
protocol: 2
presets: [n4m5, n4m6, n4m7, n6m5, n6m6]
seeds: [0, 1, 2, 3, 4]
executors:
  k: [1, 2, 3, 4, 5, 6, 7]
  total_steps: 30000          # PPO steps per k; SB3 rounds to 30,720 (15 rollouts of 8 x 256)
  args: {targets: coverable, bc_steps: 20000, bc_centre: midrange, n_envs: 8,
         eval_every: 10000, checkpoint_every: 10000}   # 30 validation episodes per check
methods:
  hrl:                          # Ours (HRL): executors, then a coordinator trained by PPO
    total_steps: 60000          # decisions -> 60,416 (59 rollouts of 8 x 128) x 5 control steps
    args: {n_envs: 8, batch_size: 256, row_context: true, checkpoint_every: 5000}
  hrl_bc:                       # variant: imitate the Oracle's assignment, then PPO; same budget
    total_steps: 50000          # 10,000 demonstration + 50,176 PPO decisions
    args: {bc_decisions: 10000, n_envs: 8, batch_size: 256, row_context: true,
           checkpoint_every: 5000}
  mappo:
    total_steps: match
    args: {n_envs: 8}
  mappo_bc:                     # variant: clone the scripted policy (140,000 steps), then PPO
    total_steps: match
    args: {n_envs: 8}
  maddpg:
    total_steps: match
    args: {n_envs: 8}
validation: {every: 100000, episodes: 30}  # best checkpoint: every 100,000 control steps
search:
  presets: [n4m6, n6m6]         # one n4 and one n6 preset
  seeds: [0, 1]                 # two training seeds: 4 runs per trial
  fraction: 0.25                # of each method's budget (the hierarchy's trials over their own
                                # quarter-budget executors, one set per seed)
  trials: 6
  sampler_seed: 0
  val_episodes: 30              # selection episodes per run
  confirm: {top: 3, preset: n4m6, seed: 0}   # the 3 best, at the full budget
  space:                        # the same roles in the same order: lr, discount, exploration,
                                # width; then MADDPG's own: target-network rate, update ratio
    hrl: {learning_rate: [log, 5.0e-6, 5.0e-3], gamma: [horizon, 0.9, 0.995, 5],
          ent_coef: [log, 1.0e-5, 1.0e-2], hidden: [choice, 16, 32, 64, 128]}
    mappo: {lr: [log, 5.0e-6, 5.0e-3], gamma: [horizon, 0.9, 0.995, 1],
            ent_coef: [log, 1.0e-4, 1.0e-1], hidden: [choice, 16, 32, 64, 128]}
    maddpg: {lr: [log, 5.0e-6, 5.0e-3], critic_lr: [times, lr, 2], gamma: [horizon, 0.9, 0.995, 1],
             explore_eps: [log, 0.01, 0.5], hidden: [choice, 16, 32, 64, 128],
             tau: [log, 0.002, 0.05], train_every: [choice, 2, 4, 8]}
evaluate: {episodes: 50, val_episodes: 30}
