"""``make quickstart``: the main job on the embedded default, end to end.

1. collect the car-door connector on Table IV's 3x10x10 grid (300 demos + 30 validation demos; the
   ``cpu`` scale's demo set, experiments/scales.py) with the human-like expert, at the ``cpu``
   preset's 96 px. It was the 3x6x6 grid (108 demos) until the error budget's ``300 demos`` row
   beat it on every connector under ``hardware`` (issue 37);
2. train the ``cpu`` preset with seed 0;
3. evaluate 30 unseen test poses in the twin, writing a video of every failure and of one success;
4. print the success table and point to the plots and videos.

Every step resumes: a second run reuses the dataset and the trained run in OUT.
``--scripted`` instead prints the scripted controllers' table on every connector and setup.
"""

from __future__ import annotations

import dataclasses
import json
from dataclasses import dataclass
from pathlib import Path

import tyro


@dataclass
class QuickstartArgs:
    """Collect, train and evaluate the car-door connector on the CPU preset."""

    out: Path = Path("outputs/quickstart")
    """Where the dataset, the run, the videos and the result go."""
    trials: int = 30
    """J unseen test trials."""
    seed: int = 0
    realism: str = "hardware"
    """The twin's realism profile (sim/realism.py): hardware | ideal. Each profile gets its own
    dataset and run under OUT."""
    scripted: bool = False
    """Only print the scripted controllers (expert, blind) on every connector and setup."""


def _scripted(args: QuickstartArgs) -> int:
    from connector_bc.evaluation.report import print_table
    from connector_bc.evaluation.scripted_table import scripted_table

    rows = scripted_table(trials=args.trials, seed=args.seed, realism=args.realism)
    print_table(rows, f"scripted controllers, {args.trials} random start poses each (seed {args.seed}), "
                      f"realism {rows[0]['realism']}")
    return 0


def quickstart_demos(realism: str, seed: int):
    """The store the quickstart collects: the ``cpu`` scale's Table IV car-door set
    (experiments/studies.dataset), so that the quickstart and the headline table collect the same
    demos, with the quickstart's seed."""
    from connector_bc.experiments.scales import get_scale
    from connector_bc.experiments.studies import CAR_DOOR_SETUP, dataset

    scale = dataclasses.replace(get_scale("cpu"), realism=realism)
    spec = dataset(scale, scale.car_door, CAR_DOOR_SETUP, scale.connectors_grid, scale.connectors_val)
    return dataclasses.replace(spec, seed=seed)


def quickstart(argv: list[str], prog: str) -> int:
    args = tyro.cli(QuickstartArgs, args=argv, prog=prog)
    if args.scripted:
        return _scripted(args)
    import time

    from connector_bc.cli import main
    from connector_bc.evaluation.report import console, print_run_table
    from connector_bc.evaluation.runs import evaluate_runs
    from connector_bc.experiments.studies import grid_size
    from connector_bc.provenance import provenance

    out = console()
    from connector_bc.sim.realism import resolve_realism

    profile = resolve_realism(args.realism)
    realism = profile.spec
    # Named by the profile's values, so that a recalibrated profile never resumes an older store.
    tag = "" if realism == "ideal" else "_" + profile.values_id.replace("@", "-")
    spec = quickstart_demos(realism, args.seed)
    demos = grid_size(spec.grid)
    # named by the demo count too, so that an older 108-demo store or run is never resumed as this one
    data, run, videos = (args.out / f"car_door_{demos}{tag}.zarr", args.out / f"run_cpu_{demos}demos_seed0{tag}",
                         args.out / f"videos_{demos}demos{tag}")
    start = time.perf_counter()
    out.rule(f"1/3 collect: car_door, grid {spec.grid.replace(',', 'x')} ({demos} demos) + {spec.val} validation demos")
    rc = main(spec.collect_argv(data) + (["--resume"] if data.exists() else []))
    if rc:
        return rc
    out.rule("2/3 train: cpu preset, seed 0")
    rc = main(["train", "--data", str(data), "--out", str(run), "--preset", "cpu", "--seed", str(args.seed),
               "--trials", "0", "--threads", "2"] + (["--resume"] if (run / "last").exists() else []))
    if rc:
        return rc
    out.rule(f"3/3 evaluate: {args.trials} unseen start poses")
    result = evaluate_runs(run, args.trials, video_dir=videos)
    result["provenance"] = provenance(["connector-bc", "quickstart", *argv])
    (args.out / "result.json").write_text(json.dumps(result, indent=2))
    print_run_table(result, f"car_door, cpu preset, seed {args.seed}, realism {realism}: {args.trials} unseen trials")
    out.print("One seed on 30 poses spreads by about ±15 points (the 95 % CI column): a difference of a few "
              "points between two runs is no difference.")
    minutes = (time.perf_counter() - start) / 60
    out.print(f"done in {minutes:.1f} min. Loss curve: {run / 'loss_curve.png'}; TensorBoard: "
              f"tensorboard --logdir {run / 'tensorboard'}; videos: {videos}/ (every failure and one success); "
              f"full result: {args.out / 'result.json'}")
    return 0
