#!/usr/bin/env bash
# Copy finished improve chains from runs/ into docs/results/: the tables, figures, configs, the
# per-round evaluations and rollout logs; never the stores or the trained rounds (they stay in runs/).
# Usage: scripts/copy_improve_results.sh SRC_CHAIN DEST_DIR
set -euo pipefail
src=${1:?an improve chain folder}
dest=${2:?a folder under docs/results}
[ -f "$src/improve.json" ] || { echo "$src/improve.json: missing; the chain has not finished" >&2; exit 2; }
mkdir -p "$dest"
cp "$src"/improve.json "$src"/improve.md "$src"/improve.png "$src"/improve_config.json "$dest"/
for round in "$src"/round*; do
  name=$(basename "$round")
  mkdir -p "$dest/$name"
  for f in "$round"/evaluation*.json "$round"/rollouts.jsonl "$round"/summary.json; do
    [ -f "$f" ] && cp "$f" "$dest/$name/"
  done
done
echo "$src -> $dest"
