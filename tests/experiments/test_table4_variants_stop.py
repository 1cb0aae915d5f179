"""scripts/table4_variants.py leaves no worker running after SIGTERM or SIGINT (issue 39): the
first signal stops the worker gracefully (it gets SIGINT and saves), a second one terminates a
worker that is still saving, and the driver exits."""

from __future__ import annotations

import signal
import time
from pathlib import Path

import pytest
from stop_helpers import alive, driver_and_worker, gone_within, wait_for

DRIVER = Path(__file__).with_name("table4_stop_driver.py")


@pytest.mark.parametrize(("save", "signals"), [
    ("fast", [signal.SIGTERM]),  # the backend's stop path: the worker is interrupted and ends
    ("slow", [signal.SIGTERM, signal.SIGTERM]),  # a second signal terminates a worker still saving
    # started with `&` from a script (SIGINT ignored, which the driver ignored too), then
    # `kill -INT` twice: the worker never saw the first, which the driver waits on; the second ends it
    ("slow", [signal.SIGINT, signal.SIGINT]),
])
def test_a_stopped_driver_leaves_no_worker_running(tmp_path, save, signals):
    with driver_and_worker(DRIVER, [str(tmp_path), save], tmp_path,
                           ignore_sigint=signals[0] == signal.SIGINT) as (driver, worker):
        driver.send_signal(signals[0])
        if len(signals) > 1:
            if signals[0] == signal.SIGTERM:  # forwarded: the worker is in its (slow) save
                assert wait_for(tmp_path / "interrupted", 20)
            else:
                time.sleep(2.0)  # the driver is in its graceful wait (two pending signals would merge)
            assert alive(worker)
            driver.send_signal(signals[1])
        out, err = driver.communicate(timeout=30)
        assert gone_within(worker, 10), f"worker {worker} outlived its driver"
    assert "table4_variants: stopped" in err, err[-2000:]
    if signals[0] == signal.SIGTERM:
        assert (tmp_path / "interrupted").read_text() == "yes", err[-2000:]
