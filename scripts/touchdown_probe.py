"""Where a trained BC policy first touches the socket's face, and how far it slides after (issue 37).

Rolls a run out on the first N fresh poses of seed ``--stream`` (1000: seed 0's fresh test poses,
the budget's) and records, per trial, the plug's true lateral offset from the mouth and its yaw at
the first step the tip is within 0.3 mm of the mouth plane, and the lateral path it travels from
there on. It tells a policy that aims wrong from one that aims right and then fails to insert.
Prints the summary and writes the JSON (with every trial).

    MUJOCO_GL=egl .venv/bin/python scripts/touchdown_probe.py RUN --connector car_door --realism hardware-2 \\
        --trials 30 --json docs/results/hardware-2/touchdown_car_door_hardware-2.json
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

import numpy as np

from connector_bc.connectors import default_setup, load_connector
from connector_bc.evaluation.controllers import controller_factory
from connector_bc.evaluation.runner import evaluate_controller, random_start_poses

TOUCH_HEIGHT = 0.3e-3
"""m above the mouth plane that counts as touching the face."""


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("run", type=Path)
    parser.add_argument("--connector", default="car_door")
    parser.add_argument("--realism", default="hardware")
    parser.add_argument("--trials", type=int, default=30)
    parser.add_argument("--stream", type=int, default=1000)
    parser.add_argument("--json", type=Path, required=True)
    args = parser.parse_args()

    spec, setup = load_connector(args.connector), default_setup(args.connector)
    controller = controller_factory(str(args.run), setup, realism=args.realism)(spec)
    poses: list[list[np.ndarray]] = []

    class Recording:  # the run's controller, recording the true relative pose of every step
        def reset(self):
            controller.reset()
            poses.append([])

        def select_action(self, obs, info):
            poses[-1].append(np.asarray(info["privileged"]["relative_pose"]).copy())
            return controller.select_action(obs, info)

    result = evaluate_controller(lambda _: Recording(), spec, setup, random_start_poses(spec, args.trials, args.stream),
                                 image_size=96, seed=args.stream, progress=False, realism=args.realism)
    rows = []
    for episode, trace in zip(result["episodes"], poses):
        P = np.stack(trace)  # (T, 4): dx, dy, dz, dyaw in the socket frame
        touch = np.flatnonzero(P[:, 2] < TOUCH_HEIGHT)
        t0 = int(touch[0]) if len(touch) else len(P) - 1
        after = P[t0:, :2]
        rows.append({"success": episode["success"], "failure": episode["failure"],
                     "touch_lateral_mm": float(np.hypot(*P[t0, :2]) * 1e3), "touch_yaw_deg": float(np.degrees(P[t0, 3])),
                     "slide_mm": float(np.sum(np.hypot(*np.diff(after, axis=0).T)) * 1e3) if len(after) > 1 else 0.0})
    ok = [r["touch_lateral_mm"] for r in rows if r["success"]]
    bad = [r["touch_lateral_mm"] for r in rows if not r["success"]]
    summary = {"run": str(args.run), "connector": args.connector, "realism": args.realism, "trials": args.trials,
               "stream": args.stream, "successes": len(ok),
               "touch_lateral_median_mm": {"success": float(np.median(ok)) if ok else None,
                                           "failure": float(np.median(bad)) if bad else None},
               "touch_lateral_all_median_mm": float(np.median([r["touch_lateral_mm"] for r in rows])),
               "slide_median_mm_failures": float(np.median([r["slide_mm"] for r in rows if not r["success"]])) if bad else None,
               "rows": rows}
    args.json.parent.mkdir(parents=True, exist_ok=True)
    args.json.write_text(json.dumps(summary, indent=1) + "\n")
    print({k: v for k, v in summary.items() if k != "rows"})


if __name__ == "__main__":
    main()
