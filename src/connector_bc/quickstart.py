"""``make quickstart``: the main job on the embedded default.

Until a trained policy exists this runs the scripted controllers (the privileged expert and the
blind push) on every connector and both setups and prints the table.
"""

from __future__ import annotations

from dataclasses import dataclass

import tyro


@dataclass
class QuickstartArgs:
    """Run the main job on the embedded default."""

    trials: int = 10
    """Trials per connector, setup and policy."""
    seed: int = 0


def quickstart(argv: list[str], prog: str) -> int:
    args = tyro.cli(QuickstartArgs, args=argv, prog=prog)
    from connector_bc.evaluation.report import print_table
    from connector_bc.evaluation.scripted_table import scripted_table

    rows = scripted_table(trials=args.trials, seed=args.seed)
    print_table(rows, f"scripted controllers, {args.trials} random start poses each (seed {args.seed})")
    return 0
