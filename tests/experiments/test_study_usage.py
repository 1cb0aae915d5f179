"""`connector-bc study --help`: the short usage names the options a user needs first (issue 39:
--realism was missing, though a `hardware` study cannot be run without it)."""

from __future__ import annotations

from connector_bc.experiments.commands import study


def test_the_study_usage_lists_realism_rows_and_work(capsys):
    assert study(["--help"], "connector-bc study") == 0
    usage = capsys.readouterr().out
    for flag in ("--realism", "--rows", "--work", "--seeds", "--trials", "--workers"):
        assert flag in usage, flag
    assert "budget" in usage  # the study list comes from STUDY_NAMES
