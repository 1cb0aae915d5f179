"""The realism study's report: each factor's cost, each row's history gain, and the findings."""

import dataclasses

from connector_bc.experiments.cells import Paths
from connector_bc.experiments.report import write_report
from connector_bc.experiments.scales import SCALES
from connector_bc.experiments.studies import run_studies

# k = 10 success per profile (k = 1 is 20 % everywhere): the operator costs 40 points from hardware
# and 30 from ideal, the camera 10 from each; ideal's history gain is 70.
K10 = {"ideal": 0.9, "hardware": 0.3, "hardware:operator=off": 0.7, "hardware:camera=off": 0.4,
       "ideal:operator=on": 0.6, "ideal:camera=on": 0.8}


def _score(cell):
    rate = 0.2 if cell.history == 1 else K10.get(cell.data.realism, 0.3 if "hardware" in cell.data.realism else 0.9)
    return rate, 0.03


def test_the_report_names_the_costliest_factor_and_the_history_gains(tmp_path, fake_backend):
    hardware = dataclasses.replace(SCALES["cpu"], realism="hardware")
    # hardware - operator has seed 0 only: its finding must say so
    partial = fake_backend(_score, fail=lambda cell: cell.data.realism == "hardware:operator=off" and cell.seed > 0)
    run_studies("realism", hardware, Paths(tmp_path), partial, command="realism run")
    rep = next(r for r in write_report(tmp_path)["reports"] if r.name == "realism")
    rows = {r["row"]: r for r in rep.table.rows}
    assert round(rows["hardware - operator"]["cost"], 6) == 40.0 and round(rows["hardware - camera"]["cost"], 6) == 10.0
    assert round(rows["ideal + operator"]["cost"], 6) == 30.0 and round(rows["ideal + camera"]["cost"], 6) == 10.0
    assert rows["hardware"]["cost"] is None and round(rows["ideal"]["gain"], 6) == 70.0
    notes = "\n".join(rep.notes)
    assert "From hardware: the factor that costs the most success at k = 10 is **operator**: switching it off " \
           "gives back +40.0 points (1 of 3 seeds);" in notes
    assert "From ideal: the factor that costs the most success at k = 10 is **operator**: switching it on takes " \
           "+30.0 points;" in notes
    # the operator lowers the history gain (with it, k = 10 gains less over k = 1), and no factor raises it
    assert "From ideal (history gain +70.0; the paper's Fig. 3: +66.7)" in notes
    assert "operator -30.0. No factor makes history matter more." in notes
    assert "not measured here" in notes  # the demos question: said, not guessed
    assert rep.figure is not None and rep.figure.is_file()

