#!/usr/bin/env bash
# Issue 18: a 108-demo row of the `policies` study on 100 fresh poses per seed (seed 1000 + s, the
# fresh poses of issue 17's BC evaluations, so the comparison with them is paired), one twin process
# and one thread per evaluation, two seeds at a time. An evaluation whose JSON exists is not run again.
# Usage: scripts/policies_fresh.sh car_door|D 'Diffusion (n:8)' [OUT]   (default OUT: runs/policies-fresh)
# The cells are trained by `study policies --scale cpu --realism hardware --work runs/studies-cpu-hardware`.
set -euo pipefail
cd "$(dirname "$0")/.."
connector=${1:?connector: car_door or D}
row=${2:?row of the policies study, e.g. 'Diffusion (n:8)'}
out=${3:-runs/policies-fresh}
mkdir -p "$out"
export MUJOCO_GL=egl
slug=$(echo "$row" | tr -cs 'A-Za-z0-9' '_' | sed 's/_$//')  # Diffusion (n:8) -> Diffusion_n_8
cells=$(mktemp)
# seed, run folder and --execute of each seed's cell, from the study's manifest
.venv/bin/python - "$connector" "$row" > "$cells" <<'PY'
import json, sys
from connector_bc.experiments.cells import cell_from_config
connector, row = sys.argv[1:]
out = "docs/results/studies/cpu-hardware"
entries = [e for e in json.load(open(f"{out}/studies/policies.json"))["entries"]
           if e["role"]["row"] == row and e["role"]["connector"] == connector and "curve" not in e["role"]]
if not entries:
    sys.exit(f"{out}/studies/policies.json: no 108-demo entry with row {row!r} on {connector}")
for e in entries:
    cell = cell_from_config(json.load(open(f"{out}/cells/{e['key']}.json"))["config"])
    print(cell.seed, f"runs/studies-cpu-hardware/runs/{cell.run_key}", cell.execution)
PY
while read -r seed run execute; do
  json="$out/${connector}_${slug}_seed${seed}_fresh100.json"
  [ -f "$json" ] || .venv/bin/connector-bc evaluate --policy "$run" --execute "$execute" --threads 1 \
      --seed $((1000 + seed)) --trials 100 --json "$json" > "$out/${connector}_${slug}_seed${seed}.log" 2>&1 &
  [ "$(jobs -rp | wc -l)" -lt 2 ] || wait -n
done < "$cells"
wait
ls "$out"/"${connector}_${slug}"_seed*_fresh100.json
