#!/usr/bin/env bash
# Re-creates the shipped demo sets: 110 attempted episodes per task and action space, seed 0.
set -euo pipefail
cd "$(dirname "$0")/../.."
for task in pick_and_place stack irregular elongated; do
  for dims in 5 4; do
    python -m ddpgfd_core demos --task "$task" --action-dims "$dims" --episodes 110 --seed 0 \
      --out "data/demos/${task}_${dims}d.npz" --quiet
  done
done
