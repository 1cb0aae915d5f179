#!/usr/bin/env bash
# Issue 16 under the frozen `hardware` profile, from Table IV's trained cells (k = h = 10, 108 demos):
#   car door: 3 rounds x 20 gated rollouts per seed, then the equal-effort more-demos chain, both
#             judged on the 30 stored test poses every round and on 100 fresh poses after the last;
#   A-D:      one round each, 3 seeds;
#   car_door_variants: seed 0's chain again with --update retrain (from scratch each round, the base
#             run's epochs) and with --learn-from all (every step, the corrections weighted), the two
#             flags issue 16 asks to measure against the default (finetune, operator steps only).
# Every chain resumes (`--resume`), so the script can be stopped with SIGTERM and started again.
# Usage: scripts/improve_hardware.sh car_door|car_door_variants|A|B|C|D [SEEDS...]   (default seeds 0 1 2)
# The base runs are the study's cells: runs/studies-cpu-hardware/runs/<key> (`study connectors
# --scale cpu --realism hardware --work runs/studies-cpu-hardware`); keys from its manifest.
set -euo pipefail
cd "$(dirname "$0")/.."
connector=${1:?connector: car_door, car_door_variants, A, B, C or D}
shift
seeds=("${@:-0 1 2}")
out=runs/improve-hardware
export MUJOCO_GL=egl

base_run() {  # the Table IV cell of ($connector, seed $1)
  .venv/bin/python scripts/table4_cell.py "$connector" "$1"
}

if [ "$connector" = car_door_variants ]; then
  connector=car_door
  run=$(base_run 0)
  common=(--policy "$run" --rounds 3 --episodes 20 --trials 30 --threads 1 --resume)  # the 30 stored poses only
  .venv/bin/connector-bc improve "${common[@]}" --out "$out/car_door/seed0-all" --learn-from all --epochs 3
  .venv/bin/connector-bc improve "${common[@]}" --out "$out/car_door/seed0-retrain" --update retrain
  exit 0
fi

for seed in ${seeds[@]}; do
  run=$(base_run "$seed")
  [ -f "$run/best/model.safetensors" ] || { echo "$run: not trained; run study connectors first" >&2; exit 2; }
  if [ "$connector" = car_door ]; then
    chain="$out/car_door/seed$seed"
    .venv/bin/connector-bc improve --policy "$run" --out "$chain" --rounds 3 --episodes 20 --epochs 3 \
      --trials 30 --fresh-trials 100 --threads 1 --resume
    .venv/bin/connector-bc improve --policy "$run" --out "$chain-more-demos" --baseline more-demos \
      --match "$chain" --rounds 3 --epochs 3 --trials 30 --fresh-trials 100 --threads 1 --resume
  else
    .venv/bin/connector-bc improve --policy "$run" --out "$out/$connector/seed$seed" --rounds 1 --episodes 20 \
      --epochs 3 --trials 30 --threads 1 --resume
  fi
done
