"""scripts/table4_variants.py leaves no worker running after SIGTERM or SIGINT (issue 39): the
first signal stops the worker gracefully (it gets SIGINT and saves), a second one terminates a
worker that is still saving, and the driver exits."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

DRIVER = Path(__file__).with_name("table4_stop_driver.py")


def _wait_for(path: Path, seconds: float) -> bool:
    deadline = time.monotonic() + seconds
    while time.monotonic() < deadline:
        if path.exists() and path.read_text():
            return True
        time.sleep(0.05)
    return False


def _alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    return True


def _gone_within(pid: int, seconds: float) -> bool:
    deadline = time.monotonic() + seconds
    while _alive(pid) and time.monotonic() < deadline:
        time.sleep(0.05)
    return not _alive(pid)


@pytest.mark.parametrize(("save", "signals"), [
    ("fast", [signal.SIGTERM]),  # the backend's stop path: the worker is interrupted and ends
    ("slow", [signal.SIGTERM, signal.SIGTERM]),  # a second signal terminates a worker still saving
    # started with `&` from a script (SIGINT ignored, which the driver ignored too), then
    # `kill -INT` twice: the worker never saw the first, which the driver waits on; the second ends it
    ("slow", [signal.SIGINT, signal.SIGINT]),
])
def test_a_stopped_driver_leaves_no_worker_running(tmp_path, save, signals):
    ignore = (lambda: signal.signal(signal.SIGINT, signal.SIG_IGN)) if signals[0] == signal.SIGINT else None
    driver = subprocess.Popen([sys.executable, str(DRIVER), str(tmp_path), save], stdout=subprocess.PIPE,
                              stderr=subprocess.PIPE, text=True, preexec_fn=ignore)
    worker = None
    try:
        assert _wait_for(tmp_path / "started", 60), driver.stderr.read() if driver.poll() is not None else "no start"
        worker = int((tmp_path / "started").read_text())
        driver.send_signal(signals[0])
        if len(signals) > 1:
            if signals[0] == signal.SIGTERM:  # forwarded: the worker is in its (slow) save
                assert _wait_for(tmp_path / "interrupted", 20)
            else:
                time.sleep(2.0)  # the driver is in its graceful wait (two pending signals would merge)
            assert _alive(worker)
            driver.send_signal(signals[1])
        out, err = driver.communicate(timeout=30)
        assert _gone_within(worker, 10), f"worker {worker} outlived its driver"
    finally:
        driver.kill()
        if worker is not None and _alive(worker):
            os.kill(worker, signal.SIGKILL)  # the bug this test guards against: leave nothing running
    assert "table4_variants: stopped" in err, err[-2000:]
    if signals[0] == signal.SIGTERM:
        assert (tmp_path / "interrupted").read_text() == "yes", err[-2000:]
