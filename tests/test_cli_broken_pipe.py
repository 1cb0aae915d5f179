"""A reader that closes the pipe early (`connector-bc --help | head`) ends the command quietly,
with no BrokenPipeError traceback (issue 39)."""

from __future__ import annotations

import os
import subprocess
import sys

import pytest

SIGPIPE_EXIT = 141  # 128 + SIGPIPE: what a shell reports for a tool that SIGPIPE ended


@pytest.mark.parametrize(("argv", "code"), [
    (["--help"], SIGPIPE_EXIT),
    (["dataset", "--help"], SIGPIPE_EXIT),
    (["connectors"], 1),  # a rich table: rich's Console ends its own broken pipe, as quietly, with 1
])
def test_a_closed_pipe_ends_the_command_quietly(argv, code):
    # The pipe's reader is closed before the command starts, so its first write fails every time:
    # `| head` that has read its lines, without the race of a reader that leaves in time.
    read, write = os.pipe()
    os.close(read)
    try:
        done = subprocess.run([sys.executable, "-m", "connector_bc.cli", *argv], stdout=write,
                              stderr=subprocess.PIPE, text=True, timeout=120)
    finally:
        os.close(write)
    assert done.stderr == "", done.stderr
    assert done.returncode == code


def test_head_reads_the_first_line_and_the_command_ends_quietly():
    shell = f"{sys.executable} -m connector_bc.cli --help | {sys.executable} -c 'import sys; print(sys.stdin.readline())'"
    done = subprocess.run(["bash", "-c", shell], capture_output=True, text=True, timeout=120)
    assert "usage: connector-bc" in done.stdout
    assert "Traceback" not in done.stderr and "BrokenPipeError" not in done.stderr, done.stderr
