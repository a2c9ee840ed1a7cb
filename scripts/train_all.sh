#!/usr/bin/env bash
# Train everything the project ships, in two lanes (this machine has 2 cores), then copy the
# policies into assets/policies/ with scripts/ship_policies.py. Logs go to logs/.
#   Hierarchy per preset: executors 3 x 100,352 steps (shared by all presets) + coordinator
#   30,720 decisions x 5 control steps = 454,656 control steps. MAPPO / MADDPG get 460,000.
set -euo pipefail
cd "$(dirname "$0")/.."
mkdir -p logs
PRESETS=(n4m5 n4m6 n4m7 n6m5 n6m6)
MARL_STEPS=460000
lane1() {
  python scripts/train_executor.py --k 1 2 3 --total-steps 100000 --no-progress
  for p in "${PRESETS[@]}"; do
    python scripts/train_coordinator.py --preset "$p" --executors runs/executors \
      --total-steps 30000 --learning-rate 1e-3 --n-envs 8 --batch-size 256 --gamma 0.9 \
      --row-context --eval-every 5000 --checkpoint-every 5000 --no-progress
  done
  for p in n6m6 n6m5; do
    python scripts/train_marl.py --algo maddpg --preset "$p" --total-steps $MARL_STEPS --no-progress
  done
}
lane2() {
  for p in "${PRESETS[@]}"; do
    python scripts/train_marl.py --algo mappo --preset "$p" --total-steps $MARL_STEPS --no-progress
  done
  for p in n4m5 n4m6 n4m7; do
    python scripts/train_marl.py --algo maddpg --preset "$p" --total-steps $MARL_STEPS --no-progress
  done
}
( time lane1 ) > logs/lane1.log 2>&1 &
( time lane2 ) > logs/lane2.log 2>&1 &
wait
python scripts/ship_policies.py
