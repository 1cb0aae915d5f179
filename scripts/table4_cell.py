"""Print the run folder of Table IV's `hardware` cell for (CONNECTOR, SEED), from the study's manifest.

Usage: .venv/bin/python scripts/table4_cell.py car_door|A|B|C|D SEED
The cells are trained by `study connectors --scale cpu --realism hardware --work runs/studies-cpu-hardware`.
"""

import json
import sys

MANIFEST = "docs/results/studies/cpu-hardware/studies/connectors.json"
RUNS = "runs/studies-cpu-hardware/runs"

row, seed = sys.argv[1], int(sys.argv[2])
with open(MANIFEST) as f:
    keys = [e["key"] for e in json.load(f)["entries"] if e["role"]["row"] == row and e["seed"] == seed]
if len(keys) != 1:
    sys.exit(f"{MANIFEST}: entries with row {row!r}, seed {seed}: {len(keys)}, expected 1")
print(f"{RUNS}/{keys[0]}")
