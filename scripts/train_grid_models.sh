#!/usr/bin/env bash
# Reproduce the shipped grid-world models (models/grid/) with the project's own
# commands: IRL for the three behaviours, then Q-learning of the nine networks.
#   bash scripts/train_grid_models.sh [--overwrite]   (JOBS=2 trainings in parallel)
set -euo pipefail
cd "$(dirname "$0")/.."
extra=("$@")
jobs="${JOBS:-2}"
for b in content nervous fall; do
    npst-robot irl --scenario grid --behaviour "$b" --preset fast --seed 0 \
        --out "models/grid/rewards/$b" "${extra[@]}"
done
for b in content nervous fall; do
    for a in dqn sqn drqn; do
        echo "$b $a"
    done
done | xargs -P "$jobs" -n 2 sh -c 'npst-robot train --scenario grid --behaviour "$0" --arch "$1" \
    --preset fast --seed 0 --reward "models/grid/rewards/$0" --out "models/grid/$0-$1" '"${extra[*]:-}"' \
    > "models/grid/$0-$1.log" 2>&1 && echo "done $0 $1" || { echo "FAILED $0 $1"; exit 255; }'
npst-robot evaluate --scenario grid --shipped --vanilla
