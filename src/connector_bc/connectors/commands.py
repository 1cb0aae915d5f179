"""``connector-bc connectors``."""

from __future__ import annotations

from dataclasses import dataclass

import tyro


@dataclass
class ConnectorsArgs:
    """List the shipped connector specs, or check a user's spec file."""

    check: str | None = None
    """A path to a .toml spec to validate and show."""


def list_connectors(argv: list[str], prog: str) -> int:
    args = tyro.cli(ConnectorsArgs, args=argv, prog=prog)
    from rich.console import Console
    from rich.table import Table

    from connector_bc.connectors import SpecError, available_connectors, load_connector
    from connector_bc.console import console

    try:
        specs = [load_connector(args.check)] if args.check else [load_connector(n) for n in available_connectors()]
    except SpecError as err:
        # markup=False: a message names TOML tables such as [plug], which rich would eat as tags
        Console(stderr=True).print(f"invalid connector spec: {err}", markup=False, highlight=False)
        return 2
    rows = [s.summary_row() for s in specs]
    table = Table(title="connectors")
    for col in rows[0]:
        table.add_column(col)
    for row in rows:
        table.add_row(*(str(v) for v in row.values()))
    console().print(table)
    return 0
