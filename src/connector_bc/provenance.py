"""Where a result came from, written beside it: the commit, whether the tree had changes, the
numerics version (connector_bc/numerics.py), the command and the machine. A number in the README
points at a JSON that carries this, so the staleness check (experiments/headlines.py) can tell a
number that today's code would not give."""

from __future__ import annotations

import os
import platform
import subprocess
import sys
import time
from pathlib import Path
from typing import Any

from connector_bc.numerics import NUMERICS_VERSION


def _git(*args: str) -> str | None:
    root = Path(__file__).resolve().parents[2]  # the checkout holding src/connector_bc (an editable install)
    try:
        out = subprocess.run(["git", "-C", str(root), *args], capture_output=True, text=True, timeout=10, check=True)
    except (OSError, subprocess.SubprocessError):
        return None  # an installed wheel, or no git: the version is still recorded
    return out.stdout.strip()


def provenance(command: list[str] | None = None) -> dict[str, Any]:
    from connector_bc import __version__

    status = _git("status", "--porcelain", "--untracked-files=no")
    return {
        "commit": _git("rev-parse", "HEAD"), "dirty": None if status is None else bool(status),
        "package_version": __version__, "numerics": NUMERICS_VERSION,
        "command": " ".join(command if command is not None else sys.argv),
        "machine": {"hostname": platform.node(), "cpu_count": os.cpu_count(), "python": platform.python_version()},
        "finished": time.strftime("%Y-%m-%dT%H:%M:%S%z"),
    }


__all__ = ["provenance"]
