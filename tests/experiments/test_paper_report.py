"""The one-page report over a folder of study folders: profiles side by side, the paper once, the claims."""

import dataclasses
import json
import re
from pathlib import Path

import pytest

from connector_bc.cli import main
from connector_bc.experiments.cells import Paths
from connector_bc.experiments.paper_report import merged_table, render, study_folders
from connector_bc.experiments.scales import SCALES
from connector_bc.experiments.studies import run_studies


def _score(hardware: bool):
    def score(cell):
        if cell.kind == "baseline":
            return 0.5, None
        sr = 0.9 if cell.sensor == "feedforward" else 0.7
        return (sr - 0.4 if hardware else sr) + 0.03 * (cell.seed - 1), 0.03

    return score


@pytest.fixture(scope="module")
def root(tmp_path_factory, fake_backend):
    root = tmp_path_factory.mktemp("studies")
    cpu = SCALES["cpu"]
    run_studies("sensor,connectors", cpu, Paths(root / "cpu"), fake_backend(_score(False)), command="ideal run")
    hardware = dataclasses.replace(cpu, realism="hardware")
    run_studies("sensor", hardware, Paths(root / "cpu-hardware"), fake_backend(_score(True)), command="hardware run")
    run_studies("sensor", SCALES["tiny"], Paths(root / "tiny"), fake_backend(_score(False)), command="smoke")
    (root / "baselines").mkdir()
    for profile, sr in (("hardware", 0.3), ("ideal", 0.8)):  # as experiments.baseline_results --json writes them
        records = [{"policy": p, "connector": "car_door", "setup": "car_door", "trials": 50, "success_rate": sr,
                    "failures": {"jammed": 5, "missed": 0}, "realism": profile} for p in ("stride", "spiral")]
        records.append({**records[0], "connector": "D", "setup": "positioning"})
        (root / "baselines" / f"{profile}.json").write_text(json.dumps(records))
    return root


@pytest.fixture(scope="module")
def written(root):
    return render(root)


def test_smoke_scale_folders_are_left_out(root):
    assert [p.name for p in study_folders(root)] == ["cpu", "cpu-hardware"]


def test_each_profile_gets_its_columns_and_the_paper_comes_once(written):
    folders = written["folders"]
    assert [f.label for f in folders] == ["ideal", "hardware"]
    table = merged_table("sensor", folders)
    headers = [c.header for c in table.columns]
    assert headers[:1] == ["Model"] and "μ_SR · ideal" in headers and "μ_SR · hardware" in headers
    assert headers.count("paper μ_SR") == 1 and "MSE · ideal" not in headers  # headline columns only
    ff = next(r for r in table.rows if r["model"] == "Feedforward")
    assert ff["mu_sr@ideal"] == pytest.approx(90.0, abs=0.5) and ff["mu_sr@hardware"] == pytest.approx(50.0, abs=0.5)
    assert ff["paper_mu_sr"] == 96.7
    # a study that only one profile ran keeps every column of that profile and names the missing one
    page = written["index"].read_text()
    assert "Connector geometries" in page and "not run under hardware" in page


def test_the_claims_summary_has_a_verdict_per_profile(written):
    rows = {r["id"]: r for r in written["claims"]}
    assert rows["sensor_feedforward_best"]["ideal"].verdict == rows["sensor_feedforward_best"]["hardware"].verdict
    assert "hardware" not in rows["connectors_high"]
    page = written["index"].read_text()
    summary = page[page.index("id='claims'"):]
    assert summary.count("<tr>") == len(rows) + 1 and "not run" in summary
    claims_md = (written["index"].parent / "claims.md").read_text()
    assert claims_md.count("\n") == len(rows) + 2 and "| `ideal` | `hardware` |" in claims_md


def test_the_page_links_every_folder_report_and_figure(written):
    index = written["index"]
    for link in re.findall(r"(?:src|href)='([^'#]+)'", index.read_text()):
        assert (index.parent / link).resolve().is_file(), link


def test_cli_renders_a_root_and_names_an_empty_one(root, tmp_path, capsys):
    assert main(["study", "report", str(root)]) == 0
    out = capsys.readouterr().out
    assert "sensor_feedforward_best: ideal:" in out and "report:" in out
    assert main(["study", "report", str(tmp_path)]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and str(tmp_path) in err and "no studies/ folder" in err
    assert Path(root / "report" / "index.html").is_file()


def test_the_baselines_table_lines_up_the_profiles_and_the_papers_stride(written):
    page = written["index"].read_text()
    assert "Rule-based baselines" in page and list(written["baselines"]) == ["ideal", "hardware"]
    body = page.split("id='baselines'")[1].split("</table>")[0]
    rows = re.findall(r"<tr>(.*?)</tr>", body.split("<tbody>")[1])
    assert len(rows) == 3
    cells = [re.findall(r"<td>(.*?)</td>", r) for r in rows]
    assert cells[0][:3] == ["car_door", "car_door", "stride"]
    assert cells[0][3] == "80.0" and cells[0][6] == "30.0" and cells[0][5] == "jammed 5" and cells[0][-1] == "76.7"
    assert cells[2][:3] == ["D", "positioning", "stride"] and cells[2][-1] == "—"  # the paper has no D baseline


def test_the_page_names_table_i_rows_without_a_cell_and_gives_the_cost_per_cell(tmp_path, fake_backend):
    hardware = dataclasses.replace(SCALES["cpu"], realism="hardware")
    run_studies("backbones", hardware, Paths(tmp_path / "cpu-hardware"),
                fake_backend(_score(True), fail=lambda c: c.vision == "resnet18"), command="hardware run")
    written = render(tmp_path)
    page = written["index"].read_text()
    assert "Not run (no finished cell): resnet18 / 64px." in page
    headers = [c.header for c in merged_table("backbones", written["folders"]).columns]
    assert "s / cell · hardware" in headers and "μ_SR · hardware" in headers
