"""Issue 37's fidelity table: the twin's μ_SR against the paper's, split into the calibration set
(Fig. 3, Fig. 4) and the held-out set (Tables II-IV, the stride search)."""

import pytest

from connector_bc.experiments.fidelity import CALIBRATION, HELD_OUT, POINTS, fidelity
from connector_bc.experiments.report_tables import Column, StudyReport, Table


def _report(name, rows):
    keys = sorted({k for r in rows for k in r})
    return StudyReport(name, name, {}, Table([Column(k, k) for k in keys], rows))


def _profile(k1, k10, table_iv_a):
    return {
        "history-horizon": _report("history-horizon", [
            {"x": 1, "mu_sr_k": k1, "paper_mu_sr_k": 30.0}, {"x": 10, "mu_sr_k": k10, "paper_mu_sr_k": 96.7}]),
        # Table IV's page is transposed and formatted: one row per metric, a column per connector
        "connectors": _report("connectors", [{"metric": "μ_SR", "A": f"{table_iv_a:.1f}", "paper_A": "93.3",
                                              "D": "—", "paper_D": "93.3"}]),
    }


def test_each_profiles_mae_is_over_the_points_it_ran_on_each_set():
    baselines = {"hardware": [{"policy": "stride", "connector": "car_door", "setup": "car_door", "success_rate": 0.28,
                               "trials": 50},
                              {"policy": "stride", "connector": "car_door", "setup": "car_door", "success_rate": 0.32,
                               "trials": 50}]}
    points, mae = fidelity({"ideal": _profile(40.0, 100.0, 73.3), "hardware": _profile(30.0, 36.7, 33.3)}, baselines)
    by_split = {r["split"]: r for r in mae.rows}
    # calibration: |40 - 30| and |100 - 96.7| for ideal; |30 - 30| and |36.7 - 96.7| for hardware
    assert by_split[CALIBRATION]["ideal"] == pytest.approx((10.0 + 3.3) / 2)
    assert by_split[CALIBRATION]["hardware"] == pytest.approx(60.0 / 2)
    assert by_split[CALIBRATION]["n@hardware"] == f"2/{sum(p.split == CALIBRATION for p in POINTS)}"
    # held-out: Table IV A (D did not run: '—') and, for hardware, the stride search pooled over seeds (30 %)
    assert by_split[HELD_OUT]["ideal"] == pytest.approx(20.0)
    assert by_split[HELD_OUT]["hardware"] == pytest.approx((60.0 + (76.7 - 30.0)) / 2)
    stride = next(r for r in points.rows if r["point"].startswith("Fig. 4, stride"))
    assert stride["hardware"] == pytest.approx(30.0) and stride["ideal"] is None and stride["paper"] == 76.7
    spiral = next(r for r in points.rows if r["point"].startswith("spiral"))
    assert spiral["split"] == "listed"  # no paper number: shown, never in the error
    assert "| calibration |" in mae.markdown()


def test_a_profile_without_the_papers_studies_has_no_error_rather_than_zero():
    _, mae = fidelity({"hardware-2": {}}, {})
    assert all(r["hardware-2"] is None and r["n@hardware-2"].startswith("0/") for r in mae.rows)
