"""The staleness check of the README's numbers (experiments/headlines.py, issue 39)."""

from __future__ import annotations

import json
import warnings
from pathlib import Path

from connector_bc.experiments.headlines import check, describe, main
from connector_bc.numerics import NUMERICS_VERSION

ROOT = Path(__file__).resolve().parents[1]


def test_every_registered_headline_is_printed_and_the_stale_ones_are_listed():
    checks = check(ROOT)
    assert checks, "docs/results/headlines.toml registers no number"
    absent = [describe(c) for c in checks if not c.in_doc]
    assert not absent, f"the README no longer prints these registered numbers: {absent}"
    missing = [describe(c) for c in checks if c.problem]
    assert not missing, missing
    stale = [describe(c) for c in checks if c.stale]
    if stale:  # listed in `make test`'s summary, not a failure: they are seen, and re-measured by issue
        warnings.warn(f"{len(stale)} headline numbers come from other numerics than today's {NUMERICS_VERSION}: "
                      + "; ".join(stale), stacklevel=1)


def test_a_result_of_another_numerics_is_listed_as_stale(tmp_path, capsys):
    (tmp_path / "docs" / "results").mkdir(parents=True)
    (tmp_path / "README.md").write_text("quickstart: **6/30**; old: 15/30\n")
    (tmp_path / "new.json").write_text(json.dumps({"provenance": {"numerics": NUMERICS_VERSION}}))
    (tmp_path / "old.json").write_text(json.dumps({"finished": "2026-12-16T10:00:00+0000"}))  # numerics 0
    (tmp_path / "docs" / "results" / "headlines.toml").write_text(
        '[[headline]]\nwhat = "new"\ndoc = "README.md"\ntext = "**6/30**"\nsource = "new.json"\n'
        '[[headline]]\nwhat = "old"\ndoc = "README.md"\ntext = "15/30"\nsource = "old.json"\n'
        '[[headline]]\nwhat = "gone"\ndoc = "README.md"\ntext = "99/30"\nsource = "new.json"\n')
    checks = check(tmp_path)
    assert [c.stale for c in checks] == [False, True, False] and [c.in_doc for c in checks] == [True, True, False]
    assert main(["--root", str(tmp_path)]) == 1  # a registered number the README lost
    out = capsys.readouterr()
    assert "STALE: README.md: old ('15/30') <- old.json: 1 under numerics 0" in out.out
    assert "README.md no longer prints '99/30'" in out.err
