"""``connector-bc finetune-rl`` (finetune/train.py) and ``connector-bc finetune-rl report`` (finetune/report.py)."""

from __future__ import annotations

import tyro

from connector_bc.finetune.train import FinetuneConfig


def finetune_rl(argv: list[str], prog: str) -> int:
    if argv[:1] == ["report"]:
        return report(argv[1:], f"{prog} report")
    cfg = tyro.cli(FinetuneConfig, args=argv, prog=prog)
    from connector_bc.console import console
    from connector_bc.finetune.train import finetune

    summaries = finetune(cfg)  # an interruption (FinetuneInterrupted) ends the command in cli.main, exit 130
    for s in summaries:
        rate = s["episodes"]["success_last_100"]
        rate_text = "no training episode finished" if rate is None else \
            f"training success over the last 100 episodes {100 * rate:.0f} % (stochastic)"
        console().print(f"{s['run']}: residual {s['residual']} after {s['env_steps']} env steps, {s['seconds']:.0f} s; "
                        f"{rate_text}; evaluate it with `connector-bc evaluate --policy {s['run']}`")
    return 0


def report(argv: list[str], prog: str) -> int:
    """``finetune-rl report --evals JSON... --residuals DIR... --out DIR`` (finetune/report.py)."""
    from connector_bc.finetune.report import FinetuneReportConfig, markdown, write_report

    cfg = tyro.cli(FinetuneReportConfig, args=argv, prog=prog)
    print(markdown(write_report(cfg)))
    print(f"table {cfg.out / 'finetune_report.md'}, figure {cfg.out / 'finetune_report.png'}")
    return 0
