"""``connector-bc tune-baseline``."""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Literal

import tyro


@dataclass
class TuneBaselineArgs:
    """Tune a rule-based search on validation start poses (never the test poses) and save the best
    config as JSON (load it with ``StrideSearch.from_json(path, spec)``)."""

    policy: tyro.conf.Positional[Literal["stride", "spiral"]]
    """Which baseline to tune."""
    connector: str = "car_door"
    """A shipped connector name or a path to a .toml spec."""
    setup: Literal["car_door", "positioning"] | None = None
    """Default: car_door for the car-door connector, positioning for A-D."""
    budget: int = 8
    """Evaluations: the defaults, then one parameter at a time over its grid, until spent."""
    trials: int = 20
    """Validation trials per candidate."""
    seed: int = 20250
    """Seed of the validation poses; must differ from the test seed 0."""
    realism: str = "hardware"
    """The realism profile the validation episodes run under (sim/realism.py), as `evaluate`."""
    out: Path | None = None
    """Where to write the JSON; default: src/connector_bc/baselines/tuned/<policy>_<connector>_<setup>[_<profile id>].json."""


def tune_baseline(argv: list[str], prog: str) -> int:
    args = tyro.cli(TuneBaselineArgs, args=argv, prog=prog)
    from connector_bc.baselines import BASELINES
    from connector_bc.baselines.tuning import save_report, tune, tuned_path
    from connector_bc.connectors import load_connector
    from connector_bc.connectors import default_setup

    spec = load_connector(args.connector)
    setup = args.setup or default_setup(spec.name)
    try:
        report = tune(args.policy, BASELINES[args.policy], spec, setup, args.budget, trials=args.trials,
                      seed=args.seed, progress=True, realism=args.realism)
    except ValueError as err:
        raise SystemExit(f"{prog}: {err}") from err
    out = args.out or tuned_path(args.policy, spec.name, setup, realism=args.realism)
    save_report(report, out)
    for i, row in enumerate(report["candidates"]):
        steps = row["mean_steps_success"]
        mark = "*" if i == report["best"] else " "
        print(f"{mark} #{i:2d} success {row['success_rate']:6.1%}  steps {steps if steps is None else round(steps)}  "
              f"{row['overrides'] or 'defaults'}")
    print(f"best: #{report['best']} ({report['best_success_rate']:.1%} on {args.trials} validation poses, "
          f"seed {args.seed}) -> {out}")
    return 0
