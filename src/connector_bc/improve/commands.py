"""``connector-bc improve`` (improve/loop.py)."""

from __future__ import annotations

import tyro

from connector_bc.improve.loop import ImproveConfig


def improve(argv: list[str], prog: str) -> int:
    cfg = tyro.cli(ImproveConfig, args=argv, prog=prog)
    from connector_bc.improve.loop import improve as run, markdown

    tables = run(cfg)  # an interruption (ImproveInterrupted) ends the command in cli.main, exit 130
    for table in tables:
        print(markdown(table))
    print(f"table {cfg.out / 'improve.md'}, figure {cfg.out / 'improve.png'}")
    return 0
