#!/usr/bin/env bash
# Issue 17 under the frozen `hardware` profile: a residual (finetune-rl, PPO) on each of Table IV's
# trained cells (k = h = 10, 108 demos), then BC alone and BC + residual on the 30 stored test poses
# and on 100 fresh poses. The residual goes to <seed>/residual-kl: PPO's defaults since the KL early
# stop (finetune/train.py); <seed>/residual held the first defaults' (docs/results/residual).
# Resumable: finetune-rl continues from its last checkpoint, and an evaluation whose JSON exists is
# not run again; a larger STEPS extends a finished residual.
# Usage: scripts/residual_hardware.sh car_door|A|B|C|D STEPS [SEEDS...]   (default seeds 0 1 2)
# ENVS=2 runs two twin processes (SubprocVecEnv); the default 1 leaves a core for another job.
set -euo pipefail
cd "$(dirname "$0")/.."
connector=${1:?connector: car_door, A, B, C or D}
steps=${2:?env steps}
shift 2
seeds=("${@:-0 1 2}")
out=runs/residual-hardware/$connector
export MUJOCO_GL=egl

base_run() {  # the Table IV cell of ($connector, seed $1)
  .venv/bin/python scripts/table4_cell.py "$connector" "$1"
}

evaluate() {  # evaluate JSON RESIDUAL [--seed S --trials N]
  local json=$1 residual=$2
  shift 2
  [ -f "$json" ] || .venv/bin/connector-bc evaluate --policy "$run" --residual "$residual" --threads 1 \
    --json "$json" "$@"
}

for seed in ${seeds[@]}; do
  run=$(base_run "$seed")
  res="$out/seed$seed"
  residual_dir="$res/residual-kl"
  [ -f "$run/best/model.safetensors" ] || { echo "$run: not trained; run study connectors first" >&2; exit 2; }
  .venv/bin/connector-bc finetune-rl --policy "$run" --out "$residual_dir" --steps "$steps" --envs "${ENVS:-1}" \
    --seed "$seed" --threads 1
  fresh=$((1000 + seed))  # fresh poses: never a test pose; the same for BC and BC + residual
  evaluate "$res/bc_test30.json" none --trials 30
  evaluate "${residual_dir}_test30_${steps}.json" "$residual_dir" --trials 30
  evaluate "$res/bc_fresh100.json" none --seed "$fresh" --trials 100
  evaluate "${residual_dir}_fresh100_${steps}.json" "$residual_dir" --seed "$fresh" --trials 100
done
