"""The demonstrator's statistics on a training grid, beside the paper's human (issue 14).

Replays what ``collect`` does on the grid's training poses (same planner, same per-pose seeds, up
to 3 attempts each) without recording, and counts what a store does not keep: jams (twists that did
not drop the plug in, then a back-off) and twists per demo. Prints one markdown table row and writes
the JSON.

    MUJOCO_GL=egl .venv/bin/python scripts/demonstrator_stats.py --connector car_door --realism hardware \\
        --grid 3,6,6 --json docs/results/realism/demonstrator_car_door_hardware.json
"""

from __future__ import annotations

import argparse
import json
import time
from pathlib import Path

import numpy as np
from tqdm import tqdm

from connector_bc.connectors import default_setup, load_connector
from connector_bc.demos.collection import attempt_seed
from connector_bc.demos.demonstrators import default_demonstrator, make_demonstrator
from connector_bc.demos.planner import PlannerConfig, parse_grid, plan_start_poses
from connector_bc.rollout import run_episode
from connector_bc.sim.env import ConnectorInsertionEnv
from connector_bc.sim.robot import SimRobot


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--connector", default="car_door")
    parser.add_argument("--setup", default=None)
    parser.add_argument("--realism", default="hardware")
    parser.add_argument("--demonstrator", default=None)
    parser.add_argument("--grid", default="3,6,6")
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--max-attempts", type=int, default=3)
    parser.add_argument("--json", type=Path, default=None)
    args = parser.parse_args()

    spec = load_connector(args.connector)
    setup = args.setup or default_setup(spec.name)
    env = ConnectorInsertionEnv(spec, setup, image_size=32, realism=args.realism)
    name = args.demonstrator or default_demonstrator(env.realism)
    poses = plan_start_poses(spec, PlannerConfig(grid=parse_grid(args.grid), seed=args.seed)).train
    robot = SimRobot(env, seed=args.seed)
    steps, jams, twists, failed, given_up = [], [], [], 0, 0
    start = time.perf_counter()
    for index, pose in enumerate(tqdm(poses, desc=f"{spec.name} {env.realism.spec}", unit="demo")):
        for attempt in range(args.max_attempts):
            person = make_demonstrator(name, env, attempt_seed(args.seed, "train", index, attempt))
            result = run_episode(robot, person, pose, max_steps=env.max_steps)
            if result.success:
                steps.append(result.steps)
                jams.append(getattr(person, "jams", 0))
                twists.append(getattr(person, "twists", 0))
                break
            failed += 1
        else:
            given_up += 1
    s = np.array(steps)
    out = {"connector": spec.name, "setup": setup, "realism": env.realism.spec, "demonstrator": name,
           "grid": args.grid, "demos": len(s), "poses": len(poses), "given_up": given_up,
           "mean": float(s.mean()), "median": float(np.median(s)), "p90": float(np.percentile(s, 90)),
           "max": int(s.max()), "failed_attempts": failed, "failed_attempts_per_demo": failed / len(s),
           "jams_per_demo": float(np.mean(jams)), "twists_per_demo": float(np.mean(twists)),
           "seconds": time.perf_counter() - start,
           "paper": "human: about 120 steps on average, a tail to about 250 (the issue's reading of the paper)"}
    print("| connector | realism | demonstrator | demos | mean | median | p90 | max | failed attempts | jams / demo "
          "| twists / demo |")
    print("|---|---|---|---|---|---|---|---|---|---|---|")
    print(f"| {spec.name} | {out['realism']} | {name} | {len(s)}/{len(poses)} | {out['mean']:.0f} | {out['median']:.0f} "
          f"| {out['p90']:.0f} | {out['max']} | {failed} | {out['jams_per_demo']:.2f} | {out['twists_per_demo']:.2f} |")
    if args.json:
        args.json.parent.mkdir(parents=True, exist_ok=True)
        args.json.write_text(json.dumps(out, indent=2))


if __name__ == "__main__":
    main()
