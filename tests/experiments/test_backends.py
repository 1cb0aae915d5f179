"""The local pool's stop path: a SIGTERM of the driver reaches the workers as SIGINT, so a
training saves its resumable state and no worker is left running (orphaned) after the driver."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from connector_bc.experiments.backends import StudyTerminated, raise_terminated


def test_raise_terminated_is_an_interrupt():
    with pytest.raises(KeyboardInterrupt):
        raise_terminated(signal.SIGTERM, None)
    with pytest.raises(StudyTerminated):
        raise_terminated(signal.SIGTERM, None)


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


@pytest.mark.parametrize("sigint", ["default", "ignored"])
def test_sigterm_of_the_driver_interrupts_its_worker(tmp_path, sigint):
    # "ignored": the driver started with `&` from a script (POSIX ignores SIGINT there, and the
    # spawned workers inherit it), as CI and nohup'ed studies start it
    ignore = (lambda: signal.signal(signal.SIGINT, signal.SIG_IGN)) if sigint == "ignored" else None
    driver = subprocess.Popen([sys.executable, str(Path(__file__).with_name("sigterm_driver.py")), str(tmp_path)],
                              stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, preexec_fn=ignore)
    worker = None
    try:
        assert _wait_for(tmp_path / "started", 60), driver.stderr.read() if driver.poll() is not None else "no start"
        worker = int((tmp_path / "started").read_text())
        driver.send_signal(signal.SIGTERM)
        out, err = driver.communicate(timeout=30)
        deadline = time.monotonic() + 10
        while _alive(worker) and time.monotonic() < deadline:
            time.sleep(0.05)
        assert not _alive(worker), f"worker {worker} outlived its driver"
    finally:
        driver.kill()
        if worker is not None and _alive(worker):
            os.kill(worker, signal.SIGKILL)  # the bug this test guards against: leave nothing running
    assert (tmp_path / "interrupted").read_text() == "yes", err[-2000:]
    assert "driver stopped" in out, err[-2000:]
