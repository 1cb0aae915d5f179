"""``connector-bc finetune-rl`` (finetune/train.py)."""

from __future__ import annotations

import tyro

from connector_bc.finetune.train import FinetuneConfig


def finetune_rl(argv: list[str], prog: str) -> int:
    cfg = tyro.cli(FinetuneConfig, args=argv, prog=prog)
    from connector_bc.evaluation.report import console
    from connector_bc.finetune.train import finetune

    summaries = finetune(cfg)  # an interruption (FinetuneInterrupted) ends the command in cli.main, exit 130
    for s in summaries:
        rate = s["episodes"]["success_last_100"]
        rate_text = "no training episode finished" if rate is None else \
            f"training success over the last 100 episodes {100 * rate:.0f} % (stochastic)"
        console().print(f"{s['run']}: residual {s['residual']} after {s['env_steps']} env steps, {s['seconds']:.0f} s; "
                        f"{rate_text}; evaluate it with `connector-bc evaluate --policy {s['run']}`")
    return 0
