"""`evaluate`'s own argument checks are user errors: one line naming the flag and the value, exit
code 2, as every other (issue 39: `--trials 0` exited 1)."""

from __future__ import annotations

import pytest

from connector_bc.cli import main


@pytest.mark.parametrize(("flags", "expected"), [
    (["--trials", "0"], "connector-bc: error: --trials 0: must be >= 1"),
    (["--trials", "-3"], "connector-bc: error: --trials -3: must be >= 1"),
    (["--threads", "0"], "connector-bc: error: --threads 0: must be >= 1"),
])
def test_a_bad_trials_or_threads_is_one_line_with_exit_code_2(capsys, flags, expected):
    assert main(["evaluate", "--policy", "expert", *flags]) == 2
    err = capsys.readouterr().err.strip()
    assert err.splitlines() == [expected], err
