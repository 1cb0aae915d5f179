#!/usr/bin/env bash
# Copy one finished residual of scripts/residual_hardware.sh into docs/results/residual: its
# evaluations, its settings, summary, episodes, curve and PPO scalars (not the model: runs/ keeps it).
# Usage: scripts/copy_residual_results.sh CONNECTOR SEED STEPS [NAME]   (NAME default residual_kl_150k)
set -euo pipefail
cd "$(dirname "$0")/.."
connector=$1 seed=$2 steps=$3 name=${4:-residual_kl_150k}
src=runs/residual-hardware/$connector/seed$seed
dst=docs/results/residual/${connector}_hardware/seed$seed
mkdir -p "$dst/$name"
cp "$src/bc_test30.json" "$src/bc_fresh100.json" "$dst/"
cp "$src/residual-kl_test30_$steps.json" "$src/residual-kl_fresh100_$steps.json" "$dst/$name/"
cp "$src/residual-kl/config.json" "$dst/$name/"
for f in finetune_config.json summary.json episodes.jsonl curve.png; do cp "$src/residual-kl/train/$f" "$dst/$name/"; done
.venv/bin/python scripts/tensorboard_to_csv.py "$src/residual-kl/train/tensorboard" "$dst/$name/ppo_scalars.csv"
