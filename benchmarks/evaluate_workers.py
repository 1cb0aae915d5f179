"""`evaluate --workers N`: trials per second at 1 and 2 workers, and the ratio, in one run.

Runs the evaluation itself (runner.evaluate_controller, the code behind `connector-bc evaluate`) on
the same start poses at each worker count. The wall time includes starting the spawned workers
(each imports torch and MuJoCo and builds its env), as a user's `evaluate --workers N` pays it.
It also checks that the per-trial results are equal. The load average is printed beside the table:
the ratio means little on a machine whose cores other jobs use.

    .venv/bin/python benchmarks/evaluate_workers.py [--policy expert] [--trials 20] [--workers 1,2]
"""

from __future__ import annotations

import argparse
import os
import time


def main() -> None:
    from connector_bc.connectors import default_setup, load_connector
    from connector_bc.evaluation.parallel import ControllerRecipe
    from connector_bc.evaluation.runner import evaluate_controller, random_start_poses

    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--policy", default="expert", help="a scripted policy name or a training run's path")
    parser.add_argument("--connector", default="car_door")
    parser.add_argument("--trials", type=int, default=20)
    parser.add_argument("--image-size", type=int, default=64)
    parser.add_argument("--realism", default="ideal")
    parser.add_argument("--workers", default="1,2")
    parser.add_argument("--seed", type=int, default=0)
    args = parser.parse_args()
    os.environ.setdefault("MUJOCO_GL", "egl")
    import torch

    torch.set_num_threads(1)  # the driver's share when workers=1, as `evaluate --threads 1`
    spec = load_connector(args.connector)
    setup = default_setup(spec.name)
    poses = random_start_poses(spec, args.trials, args.seed)
    recipe = ControllerRecipe(args.policy, setup)
    rows, reference = [], None
    load_before = os.getloadavg()
    for workers in (int(w) for w in args.workers.split(",")):
        t0 = time.perf_counter()
        result = evaluate_controller(recipe, spec, setup, poses, image_size=args.image_size, seed=args.seed,
                                     progress=False, realism=args.realism, workers=workers)
        wall = time.perf_counter() - t0
        trials = [(e["success"], e["steps"], e["failure"]) for e in result["episodes"]]
        reference = reference or trials
        rows.append((workers, wall, args.trials / wall, trials == reference, result["successes"]))
    load_after = os.getloadavg()
    print(f"evaluate --policy {args.policy} --connector {spec.name} --trials {args.trials} "
          f"--image-size {args.image_size} --realism {args.realism}; {os.cpu_count()} cores, "
          f"load average {load_before[0]:.2f} before, {load_after[0]:.2f} after")
    print(f"{'workers':>7} {'wall s':>8} {'trials/s':>9} {'ratio':>6} {'successes':>9} {'= 1 worker':>10}")
    base = rows[0][2]
    for workers, wall, rate, same, successes in rows:
        print(f"{workers:>7} {wall:>8.1f} {rate:>9.2f} {rate / base:>6.2f} {successes:>9} {str(same):>10}")


if __name__ == "__main__":
    main()
