"""The local pool's stop path: a SIGTERM of the driver reaches the workers as SIGINT, so a
training saves its resumable state and no worker is left running (orphaned) after the driver."""

from __future__ import annotations

import signal
from pathlib import Path

import pytest
from stop_helpers import driver_and_worker, gone_within

from connector_bc.experiments.backends import StudyTerminated, raise_terminated


def test_raise_terminated_is_an_interrupt():
    with pytest.raises(KeyboardInterrupt):
        raise_terminated(signal.SIGTERM, None)
    with pytest.raises(StudyTerminated):
        raise_terminated(signal.SIGTERM, None)


@pytest.mark.parametrize("sigint", ["default", "ignored"])
def test_sigterm_of_the_driver_interrupts_its_worker(tmp_path, sigint):
    # "ignored": the driver started with `&` from a script, as CI and nohup'ed studies start it
    with driver_and_worker(Path(__file__).with_name("sigterm_driver.py"), [str(tmp_path)], tmp_path,
                           ignore_sigint=sigint == "ignored") as (driver, worker):
        driver.send_signal(signal.SIGTERM)
        out, err = driver.communicate(timeout=30)
        assert gone_within(worker, 10), f"worker {worker} outlived its driver"
    assert (tmp_path / "interrupted").read_text() == "yes", err[-2000:]
    assert "driver stopped" in out, err[-2000:]
