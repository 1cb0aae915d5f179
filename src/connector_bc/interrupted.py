"""The base of the exception that a long command raises when the user stops it (Ctrl-C, ``kill``)
after saving what it had. Its message says how to resume; ``cli.main`` prints it and exits 130, so
that no command needs its own catch."""

from __future__ import annotations


class Interrupted(Exception):
    """Stopped by the user; everything written so far is kept, and the message names the resume."""


__all__ = ["Interrupted"]
