"""The webcam's precision beside the budget's perception curve (issue 36): a ridge probe of the
reference policy's vision features (evaluation/probe.py) on each connector's seed-0 reference run,
written to STUDY/probes/budget.json, which `connector-bc study report STUDY` draws.

    python scripts/budget_probe.py STUDY_DIR WORK_DIR

STUDY_DIR is the budget study's --out, WORK_DIR its --work (the runs live there). The numbers come
from the approach frames (tip more than 0.3 mm above the mouth), where the aim must be read, and
from all validation frames; the figure draws the approach frames' lateral RMSE.
"""

from __future__ import annotations

import json
import math
import sys
from pathlib import Path


def main(argv: list[str]) -> int:
    if len(argv) != 2:
        raise SystemExit(__doc__)
    study, work = (Path(a) for a in argv)
    from connector_bc.evaluation.probe import probe_run
    from connector_bc.experiments.budget_report import PROBES_FILE
    from connector_bc.experiments.cells import cell_from_config

    manifest = json.loads((study / "studies" / "budget.json").read_text())
    out: dict[str, dict] = {}
    for entry in manifest["entries"]:
        role = entry["role"]
        if role.get("row") != "reference" or entry["seed"] != 0:
            continue
        cell = study / "cells" / f"{entry['key']}.json"
        if not cell.is_file():
            print(f"{cell}: not finished yet, skipped", file=sys.stderr)
            continue
        run = work / "runs" / cell_from_config(json.loads(cell.read_text())["config"]).run_key  # fresh poses: the stored key
        if not (run / "best").is_dir():
            print(f"{run}: not trained yet, skipped", file=sys.stderr)
            continue
        probe = probe_run(run)
        approach, every = probe["probes_approach"]["vision"], probe["probes"]["vision"]
        out[role["connector"]] = {
            "run": entry["key"],
            "lateral_rmse_mm": math.sqrt((approach["rmse"]["dx"] ** 2 + approach["rmse"]["dy"] ** 2) / 2),
            "dx_rmse_mm": approach["rmse"]["dx"], "dy_rmse_mm": approach["rmse"]["dy"],
            "dyaw_rmse_deg": approach["rmse"]["dyaw"], "dyaw_r2": approach["r2"]["dyaw"],
            "frames": "approach", "approach_frames": probe["approach_frames_val"],
            "pose_std_approach": probe["pose_std_val_approach"], "all_frames": every,
            "capture_range_mm": probe["capture_range_mm"],
        }
        print(role["connector"], json.dumps(out[role["connector"]]))
    path = study / PROBES_FILE
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(json.dumps(out, indent=2) + "\n")
    print(f"wrote {path}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main(sys.argv[1:]))
