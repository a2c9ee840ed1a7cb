#!/usr/bin/env bash
# The coordinator part of scripts/train_all.sh on its own (the commands that made the shipped ones).
set -euo pipefail
cd "$(dirname "$0")/.."
for p in n4m5 n4m6 n4m7 n6m5 n6m6; do
  python scripts/train_coordinator.py --preset "$p" --executors runs/executors \
    --total-steps 30000 --learning-rate 1e-3 --n-envs 8 --batch-size 256 --gamma 0.9 \
    --row-context --eval-every 5000 --checkpoint-every 5000 --no-progress
done
