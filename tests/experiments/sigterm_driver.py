"""A study driver for test_backends: one fake cell on the local pool, SIGTERM handled as the
drivers handle it. The cell writes `started` with its pid, waits, and writes `interrupted` when
SIGINT reaches it."""

from __future__ import annotations

import os
import signal
import sys
import time
from dataclasses import dataclass
from pathlib import Path


@dataclass
class WaitingCell:
    key: str
    flags: str
    seed: int = 0
    kind: str = "fake"

    def config(self) -> dict:
        return {}

    def run(self, ctx) -> dict:
        flags = Path(self.flags)
        (flags / "started").write_text(str(os.getpid()))
        try:
            time.sleep(60)
        except KeyboardInterrupt:
            (flags / "interrupted").write_text("yes")
            raise
        return {}


def main(flags: str) -> None:
    from connector_bc.experiments.backends import LocalBackend, raise_terminated
    from connector_bc.experiments.cells import CellContext, Paths

    signal.signal(signal.SIGTERM, raise_terminated)
    ctx = CellContext(paths=Paths(Path(flags) / "out", Path(flags) / "work"), device="cpu", threads=1)
    try:
        LocalBackend(workers=1, threads=1).run([WaitingCell("k0", flags)], ctx, lambda *a: None)
    except KeyboardInterrupt:
        print("driver stopped", flush=True)


if __name__ == "__main__":
    sys.path.insert(0, str(Path(__file__).parent))  # the spawned worker unpickles WaitingCell from here
    from sigterm_driver import main as _main  # the cell's class must come from an importable module

    _main(sys.argv[1])
