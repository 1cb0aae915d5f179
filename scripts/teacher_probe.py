"""Demonstrators' own success on fresh poses of a stream that no BC cell is tested on (issue 37).

The budget's teacher cells (``study budget``) run a demonstrator on the BC cells' own fresh
poses (seed 1000 + s). A demonstrator that is being designed must be judged on other poses, so
that its design is not fitted to the poses its students are tested on: this probe draws them from
``--stream`` (default 5000). Prints a markdown table with Wilson intervals and writes the JSON.

    MUJOCO_GL=egl .venv/bin/python scripts/teacher_probe.py --realism hardware-2 \\
        --demonstrators human-like-4,human-like-2 --json docs/results/hardware-2/teacher_probe.json
"""

from __future__ import annotations

import argparse
import json
import time
from pathlib import Path
from types import SimpleNamespace

from connector_bc.connectors import default_setup, load_connector
from connector_bc.demos.demonstrators import make_demonstrator
from connector_bc.evaluation.runner import evaluate_controller, random_start_poses
from connector_bc.evaluation.stats import wilson
from connector_bc.sim.realism import resolve_realism


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--realism", default="hardware-2")
    parser.add_argument("--demonstrators", default="human-like-4,human-like-2")
    parser.add_argument("--connectors", default="D,car_door")
    parser.add_argument("--trials", type=int, default=60)
    parser.add_argument("--stream", type=int, default=5000, help="seed of the fresh poses and of the env")
    parser.add_argument("--demonstrator-seed", type=int, default=7)
    parser.add_argument("--json", type=Path, default=None)
    args = parser.parse_args()

    profile = resolve_realism(args.realism)
    rows = []
    print("| connector | demonstrator | SR % [95 % CI] | successes | failures | s |\n|---|---|---|---|---|---|")
    for connector in args.connectors.split(","):
        spec = load_connector(connector)
        # what a demonstrator reads of its env: the connector and the profile (its operator factor)
        env = SimpleNamespace(unwrapped=SimpleNamespace(spec_connector=spec, realism=profile))
        for name in args.demonstrators.split(","):
            start = time.perf_counter()
            result = evaluate_controller(lambda _: make_demonstrator(name, env, seed=args.demonstrator_seed), spec,
                                         default_setup(connector), random_start_poses(spec, args.trials, args.stream),
                                         image_size=96, seed=args.stream, progress=False, label=name,
                                         realism=profile)
            low, high = wilson(result["successes"], result["trials"])
            failures: dict[str, int] = {}
            for episode in result["episodes"]:
                if episode["failure"]:
                    failures[episode["failure"]] = failures.get(episode["failure"], 0) + 1
            row = {"connector": connector, "demonstrator": name, "realism": profile.spec,
                   "successes": result["successes"], "trials": result["trials"], "wilson": [low, high],
                   "failures": failures, "stream": args.stream, "seconds": time.perf_counter() - start}
            rows.append(row)
            print(f"| {connector} | {name} | {100 * result['success_rate']:.1f} [{100 * low:.1f}, {100 * high:.1f}] | "
                  f"{result['successes']}/{result['trials']} | "
                  f"{', '.join(f'{n} {k}' for k, n in failures.items()) or '-'} | {row['seconds']:.0f} |", flush=True)
    if args.json:
        args.json.parent.mkdir(parents=True, exist_ok=True)
        args.json.write_text(json.dumps({"command": "scripts/teacher_probe.py", "args": {
            k: str(v) for k, v in vars(args).items()}, "rows": rows}, indent=1) + "\n")


if __name__ == "__main__":
    main()
