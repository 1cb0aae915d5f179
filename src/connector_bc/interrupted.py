"""The base of the exception that a long command raises when the user stops it (Ctrl-C, ``kill``)
after saving what it had. Its message says how to resume; ``cli.main`` prints it and exits 130, so
that no command needs its own catch."""

from __future__ import annotations

import signal


class Interrupted(Exception):
    """Stopped by the user; everything written so far is kept, and the message names the resume."""


def take_sigint_as_ctrl_c() -> None:
    """A process started with ``&`` from a script ignores SIGINT (POSIX), and the processes it
    spawns inherit the ignore; then ``kill -INT`` (or a driver forwarding the stop) never reaches
    the job's save-and-resume path. Restore Python's Ctrl-C handler where SIGINT is ignored."""
    if signal.getsignal(signal.SIGINT) is signal.SIG_IGN:
        signal.signal(signal.SIGINT, signal.default_int_handler)


__all__ = ["Interrupted", "take_sigint_as_ctrl_c"]
