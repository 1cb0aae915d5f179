"""The ``calibration`` page (issue 14): the cheap proxy of Fig. 3 (k = 1, 10) and Fig. 4
(m = 10, 50) that a realism profile is calibrated against, as one x-y grid per curve with the
paper's points in their own rows (``report_tables._xy_report``, shared with the realism page).
"""

from __future__ import annotations

from pathlib import Path

from connector_bc.experiments.report_tables import StudyReport, _xy_report


def report_calibration(manifest, results, paper, out: Path) -> StudyReport:
    return _xy_report(manifest, results, paper, out, "curve", manifest.get("title", "calibration"))
