"""A study driver for test_backends: one fake cell (stop_helpers.WaitingCell) on the local pool,
SIGTERM handled as the drivers handle it."""

from __future__ import annotations

import signal
import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).parent))  # the spawned worker unpickles WaitingCell from here
from stop_helpers import WaitingCell  # noqa: E402  (the cell's class must come from an importable module)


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
    main(sys.argv[1])
