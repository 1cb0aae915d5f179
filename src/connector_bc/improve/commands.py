"""``connector-bc improve`` (improve/loop.py) and ``connector-bc improve report`` (improve/report.py)."""

from __future__ import annotations

import tyro

from connector_bc.improve.loop import ImproveConfig


def improve(argv: list[str], prog: str) -> int:
    if argv[:1] == ["report"]:
        return report(argv[1:], f"{prog} report")
    cfg = tyro.cli(ImproveConfig, args=argv, prog=prog)
    import torch

    # --threads covers the rollouts and evaluations too, not only the training: torch's default (every
    # core) in two jobs on two cores made each 300-step trial about 11 s instead of about 3 s
    torch.set_num_threads(cfg.threads)
    from connector_bc.improve.loop import improve as run, markdown

    tables = run(cfg)  # an interruption (ImproveInterrupted) ends the command in cli.main, exit 130
    for table in tables:
        print(markdown(table))
    print(f"table {cfg.out / 'improve.md'}, figure {cfg.out / 'improve.png'}")
    return 0


def report(argv: list[str], prog: str) -> int:
    """``improve report --chains DIR... --baselines DIR... --out DIR`` (improve/report.py)."""
    from connector_bc.improve.report import ImproveReportConfig, markdown, write_report

    cfg = tyro.cli(ImproveReportConfig, args=argv, prog=prog)
    print(markdown(write_report(cfg)))
    print(f"table {cfg.out / 'improve_report.md'}, figure {cfg.out / 'improve_report.png'}")
    return 0
