"""What the two stop-path tests share (test_backends: the local pool; test_table4_variants_stop:
scripts/table4_variants.py): the fake cell their drivers run, and starting a driver so that
nothing is left running whatever the test asserts."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import time
from collections.abc import Iterator, Sequence
from contextlib import contextmanager
from dataclasses import dataclass
from pathlib import Path


@dataclass
class WaitingCell:
    """A fake cell: writes `started` with its pid, waits, and writes `interrupted` when SIGINT
    reaches it; with ``slow_save`` it then keeps going (a save that takes long), as a worker that
    the driver's first stop would wait on."""

    key: str
    flags: str
    slow_save: bool = False
    seed: int = 0
    kind: str = "fake"

    def config(self) -> dict:
        return {}

    def run(self, ctx) -> dict:
        flags = Path(self.flags)
        (flags / "started").write_text(str(os.getpid()))
        deadline = time.monotonic() + 60
        while time.monotonic() < deadline:
            try:
                time.sleep(deadline - time.monotonic())
            except KeyboardInterrupt:
                (flags / "interrupted").write_text("yes")
                if not self.slow_save:
                    raise
        return {}


def wait_for(path: Path, seconds: float) -> bool:
    deadline = time.monotonic() + seconds
    while time.monotonic() < deadline:
        if path.exists() and path.read_text():
            return True
        time.sleep(0.05)
    return False


def alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    return True


def gone_within(pid: int, seconds: float) -> bool:
    deadline = time.monotonic() + seconds
    while alive(pid) and time.monotonic() < deadline:
        time.sleep(0.05)
    return not alive(pid)


@contextmanager
def driver_and_worker(script: Path, args: Sequence[str], flags: Path,
                      ignore_sigint: bool) -> Iterator[tuple[subprocess.Popen, int]]:
    """Start ``script args`` and wait for its cell's worker to write `started` in ``flags``; yields
    (the driver, the worker's pid). ``ignore_sigint``: the driver starts as `&` from a script does
    (POSIX ignores SIGINT there, and the spawned workers inherit it), as CI and nohup'ed studies
    start it. On the way out both are killed, whatever the test asserted."""
    ignore = (lambda: signal.signal(signal.SIGINT, signal.SIG_IGN)) if ignore_sigint else None
    driver = subprocess.Popen([sys.executable, str(script), *args], stdout=subprocess.PIPE,
                              stderr=subprocess.PIPE, text=True, preexec_fn=ignore)
    worker = None
    try:
        assert wait_for(flags / "started", 60), driver.stderr.read() if driver.poll() is not None else "no start"
        worker = int((flags / "started").read_text())
        yield driver, worker
    finally:
        driver.kill()
        if worker is not None and alive(worker):
            os.kill(worker, signal.SIGKILL)  # the bug these tests guard against: leave nothing running
