"""The console every command prints its tables and messages to (rich).

Here, at the bottom of the layers (docs/ARCHITECTURE.md), so that any command can print without
importing a higher package; ``evaluation.report`` re-exports it."""

from __future__ import annotations

from rich.console import Console


def console() -> Console:
    """A console that does not squeeze tables to 80 columns when stdout is a pipe or a log file."""
    c = Console()
    return c if c.is_terminal else Console(width=160)
