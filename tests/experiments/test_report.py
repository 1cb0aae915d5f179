"""The report from synthetic cell results: paper columns, CSV, PNG + PDF, the HTML claim lines."""

import csv
import json
import math
import re
import shutil

import pytest

from connector_bc.cli import main
from connector_bc.experiments.cells import Paths
from connector_bc.experiments.report import write_report
from connector_bc.experiments.report_tables import paper_values, spearman
from connector_bc.experiments.scales import SCALES
from connector_bc.experiments.studies import run_studies


def paper_like(cell):
    """Success rates shaped like the paper's findings, MSE anti-aligned with success for one pair."""
    if cell.kind == "baseline":
        return 0.5, None
    sr = 0.9
    if cell.horizon == 1 and cell.history < 10 and cell.max_demos is None:
        sr = {1: 0.3, 3: 0.6, 5: 0.8, 7: 0.8}.get(cell.history, sr)
    if cell.sensor != "feedforward":
        sr = 0.7
    if cell.head != "feedforward":
        sr = 0.6
    if cell.max_demos is not None:
        sr = min(0.9, 0.2 + cell.max_demos / 150)
    mse = 0.02 if cell.sensor == "lstm" else 0.03 + 0.01 * (1 - sr)
    return sr + 0.03 * (cell.seed - 1), mse


@pytest.fixture(scope="module")
def study_dir(tmp_path_factory, fake_backend):
    out = tmp_path_factory.mktemp("study")
    summary = run_studies("paper", SCALES["cpu"], Paths(out), fake_backend(paper_like), command="connector-bc study paper")
    assert not summary["failed"]
    return out


def test_every_study_gets_markdown_csv_and_figures(study_dir):
    written = write_report(study_dir)
    report = written["dir"]
    assert written["studies"] == ["backbones", "history-horizon", "sensor", "heads", "demos", "connectors",
                                  "mse-vs-success"]
    for name in written["studies"]:
        assert (report / f"{name}.md").is_file() and (report / f"{name}.csv").is_file()
    for name in ("history-horizon", "demos", "mse-vs-success"):
        for ext in ("png", "pdf"):
            assert (report / f"{name}.{ext}").stat().st_size > 1000, (name, ext)
    sensor = (report / "sensor.md").read_text()
    assert "| Model | μ_SR | σ_SR | 95 % CI (pooled) | MSE | n_θ | seeds | paper μ_SR |" in sensor
    assert "Paired verdict, the best two rows on" in sensor  # issue 39: McNemar on the shared poses
    assert "| LSTM | 70.0 |" in sensor and "| 80.0 | 5.43 |" in sensor
    assert "scale `cpu`" in sensor and "reductions from the paper's protocol" in sensor and "96 x 96 px" in sensor
    assert "Command: `connector-bc study paper`" in sensor
    rows = list(csv.DictReader(open(report / "history-horizon.csv")))
    assert [int(r["x"]) for r in rows] == [1, 3, 5, 7, 10]
    assert float(rows[0]["mu_sr_k"]) == pytest.approx(30.0) and float(rows[0]["paper_mu_sr_k"]) == 30.0
    table4 = (report / "connectors.md").read_text()
    assert "A (twin) | A (paper)" in table4 and "6.40 (128)" in table4 and "7.50 (150)" in table4
    demos = (report / "demos.md").read_text()
    # stride-tuned once a tuned car-door config ships, the default stride search before that
    assert re.search(r"\| stride(-tuned)? \(baseline\) \|", demos) and "76.7" in demos


def test_html_has_every_table_figure_and_claim(study_dir):
    written = write_report(study_dir)
    page = written["index"].read_text()
    assert page.count("<table>") == 7
    for img in ("history-horizon.png", "demos.png", "mse-vs-success.png"):
        assert f"src='{img}'" in page
    paper = paper_values()
    verdicts = {c.id: c.verdict for c in written["claims"]}
    assert set(verdicts) == set(paper["claims"])
    for source, words in paper["claims"].values():
        assert words.replace("'", "&#x27;") in page
    assert verdicts["history_helps"] == "holds"
    assert verdicts["horizon_flat"] == "holds"
    assert verdicts["sensor_feedforward_best"] == "holds"
    assert verdicts["head_feedforward_best"] == "holds"
    assert verdicts["demos_more_is_better"] == "holds"
    assert verdicts["demos_beat_stride"] == "holds"
    assert verdicts["mse_not_success"] == "holds"  # LSTM: lowest MSE, not the best success
    assert verdicts["cnn_beats_transformer"] == "not enough cells"  # no transformer at cpu scale
    assert verdicts["bc_slower_than_demos"] == "holds"  # 150 vs 130 steps


def test_report_command_and_a_partial_study(tmp_path, fake_backend, capsys):
    out = tmp_path / "s"
    run_studies("heads", SCALES["cpu"], Paths(out), fake_backend(fail=lambda c: c.seed == 2))
    assert main(["study", "report", str(out)]) == 0
    text = (out / "report" / "heads.md").read_text()
    assert "(incomplete)" in text and "| 2/3 |" in text
    assert "report:" in capsys.readouterr().out
    assert main(["study", "report", str(tmp_path / "empty")]) == 2


def test_spearman():
    assert spearman([1, 2, 3, 4], [10, 20, 30, 40]) == pytest.approx(1.0)
    assert spearman([1, 2, 3, 4], [4, 3, 2, 1]) == pytest.approx(-1.0)
    assert math.isnan(spearman([1, 2], [1, 2])) and math.isnan(spearman([1, 2, 3], [5, 5, 5]))


@pytest.mark.parametrize("ff, other, sigma, margin, verdict", [
    (100.0, 100.0, 0.0, 0.0, "tie"), (96.7, 80.0, 0.0, 0.0, "holds"), (96.7, 90.0, 0.0, 10.0, "partly"),
    (80.0, 90.0, 0.0, 0.0, "does not hold"), (100.0, 100.0, 0.0, 10.0, "tie"),
    # Table II under hardware: 34.4 +- 5.09 against 33.3 +- 6.67, a lead inside its standard error (4.8)
    (34.4, 33.3, 5.9, 0.0, "tie"), (34.4, 23.3, 4.2, 10.0, "holds"), (30.0, 34.4, 5.9, 0.0, "tie"),
])  # fmt: skip
def test_feedforward_best_claim_verdicts(ff, other, sigma, margin, verdict):
    from connector_bc.experiments.components_report import _claim_best

    summaries = {"feedforward": {"n": 3, "mu_sr": ff, "sigma_sr": sigma},
                 "lstm": {"n": 3, "mu_sr": other, "sigma_sr": sigma}, "rocket": {"n": 3, "mu_sr": 10.0}}
    assert _claim_best(paper_values(), "sensor_feedforward_best", summaries, margin).verdict == verdict


def test_a_feedforward_claim_waits_for_every_row():
    from connector_bc.experiments.components_report import _claim_best

    summaries = {"feedforward": {"n": 3, "mu_sr": 34.4}, "transformer_full": {"n": 3, "mu_sr": 23.3},
                 "transformer_encoder": {"n": 0}}
    claim = _claim_best(paper_values(), "head_feedforward_best", summaries, 10.0, expected=3)
    assert claim.verdict == "not enough cells" and "transformer_encoder 0/3 seeds" in claim.detail
    # one seed of a row is not the row (Table III under hardware: the encoder's seed 0 at 60.0 %)
    summaries["transformer_encoder"] = {"n": 1, "mu_sr": 60.0, "sigma_sr": 0.0}
    claim = _claim_best(paper_values(), "head_feedforward_best", summaries, 10.0, expected=3)
    assert claim.verdict == "not enough cells" and "transformer_encoder 1/3 seeds" in claim.detail


def test_a_flat_demos_curve_does_not_hold_and_says_why():
    from connector_bc.experiments.demos_report import _claim_demos

    groups = {m: {"n": 3, "median_sr": 100.0} for m in (100, 200, 300)}
    claim = _claim_demos(paper_values(), groups)
    assert claim.verdict == "does not hold" and "flat" in claim.detail and "nan" not in claim.detail


def test_the_demonstrator_note_compares_each_cell_with_its_profiles_default():
    from connector_bc.experiments.report_notes import demonstrator_note

    def cell(demonstrator, realism=None):
        data = {"demonstrator": demonstrator} | ({"realism": realism} if realism else {})
        return {"config": {"data": data}}

    manifest = {"entries": [{"key": "a"}, {"key": "b"}, {"key": "c"}]}
    fine = {"a": cell("human-like-1"), "b": cell("human-like-2", "hardware")}
    assert demonstrator_note(manifest, fine) == ""  # each is its profile's default
    odd = {**fine, "c": cell("human-like-2")}
    assert "1 of 3 cells came from datasets of demonstrator human-like-2, not their profile's default human-like-1" \
        in demonstrator_note(manifest, odd)


def test_table_iv_claims_average_the_papers_rows_and_show_the_car_door_beside():
    from connector_bc.experiments.connectors_report import _claim_connectors, _claim_speed

    paper = paper_values()

    def cell(mu, bc, demo):
        return {"n": 3, "expected": 3, "mu_sr": mu, "mean_steps_bc": bc, "mean_steps_demos": demo}

    groups = {"A": cell(90.0, 110, 100), "B": cell(86.0, 120, 100), "C": cell(88.0, 100, 100),
              "D": cell(92.0, 130, 100), "car_door": cell(30.0, 300, 100)}
    high = _claim_connectors(paper, groups)
    # the car door's 30 % neither fails the claim nor drags the mean: the paper's 92.8 % is over A-D
    assert high.verdict == "holds" and "mean 89.0 % against the paper's 92.8 %" in high.detail
    assert "car_door, not in the paper's table: 30.0" in high.detail
    speed = _claim_speed(paper, groups)
    assert speed.verdict == "holds" and "(mean 1.15;" in speed.detail and "not in the paper's table: 3.00" in speed.detail


def test_the_backbones_table_lists_rows_without_cells_as_not_run_and_gives_the_cost_per_cell(tmp_path, study_dir):
    out = tmp_path / "study"
    shutil.copytree(study_dir, out)
    manifest = json.loads((out / "studies" / "backbones.json").read_text())
    for entry in manifest["entries"]:
        if entry["role"]["row"] == "resnet18 / 64px":
            (out / "cells" / f"{entry['key']}.json").unlink()
    backbones = (write_report(out)["dir"] / "backbones.md").read_text()
    assert "| s / cell | selected epoch per seed |" in backbones and "train s / epoch" in backbones
    assert "Not run (no finished cell): resnet18 / 64px." in backbones
    assert "| resnet18 / 64px |" not in backbones and "| squeezenet1_1 / 64px |" in backbones


def test_the_pretrained_page_pairs_each_row_with_the_cpu_preset_and_marks_lite0_outside_table_1(tmp_path, fake_backend):
    """Issue 38's page: a row per (connector, row), pooled SR with its interval, paired against the
    cpu preset on the same poses, the p99 latency; Lite0 named as not in the paper's Table I."""
    def score(cell):
        return (0.9 if cell.frozen and cell.pretrained else 0.5), 0.03

    run_studies("pretrained", SCALES["cpu"], Paths(tmp_path), fake_backend(score))
    page = (write_report(tmp_path)["dir"] / "pretrained.md").read_text()
    assert "| car_door | Lite0 ImageNet frozen | 224 | 90.0 [86.1, 92.9] | 90, 90, 90 | +40.0 (p " in page
    assert "| D | cpu preset | 96 | 50.0 [44.4, 55.6] | 50, 50, 50 | — |" in page
    assert "| D | Lite0 random init frozen | 224 | 50.0 [44.4, 55.6] |" in page and "| 1.5 |" in page
    assert "not in the paper's Table I" in page and "Lite0 ImageNet fine-tuned" not in page.split("|---")[1]
