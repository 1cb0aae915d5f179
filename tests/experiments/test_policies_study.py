"""The policies study (issue 18): its cells, their keys, both stages and the report, without training."""

import csv
import json
import dataclasses

import pytest

from connector_bc.experiments.cells import Paths, cell_from_config
from connector_bc.experiments.report import write_report
from connector_bc.experiments.scales import SCALES
from connector_bc.experiments.studies import POLICY_ROWS, STUDIES, bc_cell, car_door_108, policies_scale, run_studies

CPU = SCALES["cpu"]


def test_stage_one_cells_keys_and_profile():
    entries = STUDIES["policies"].stages[0](CPU, {"derived": {}})
    assert len(entries) == len(POLICY_ROWS) * 2 * len(CPU.seeds) == 24
    cells = {(e.role["connector"], e.role["row"], e.cell.seed): e.cell for e in entries}
    first = cells[("car_door", "paper FF/FF (first)", 0)]
    assert first.data.realism == "hardware" and first.data.demonstrator == "human-like-2"
    # the paper's cell keeps the key it has in every other study: no policy or execution field
    hardware = policies_scale(CPU)
    assert first.key == bc_cell(hardware, car_door_108(hardware), 0, history=10, horizon=10).key
    assert {"policy", "execution"}.isdisjoint(first.config())
    act = cells[("D", "ACT (ensemble)", 0)]
    assert act.config()["policy"] == "act" and act.config()["execution"] == "ensemble:0.01" and act.horizon == 20
    assert act.data.connector == "D" and act.data.setup == "positioning"
    dp = cells[("car_door", "Diffusion (n:8)", 1)]
    assert (dp.policy, dp.execution, dp.horizon, dp.head) == ("diffusion", "n:8", 16, None)
    assert dp.train_config(dp.data, dp.data, None or _ctx()).policy_config().kind == "diffusion"
    keys = {c.key for c in cells.values()}
    assert len(keys) == 24
    for cell in (first, act, dp):  # a result's config rebuilds the same cell
        assert cell_from_config(cell.config()).key == cell.key
    assert dataclasses.replace(first, execution="ensemble:0.01").key != first.key


def _ctx():
    from pathlib import Path

    from connector_bc.experiments.cells import CellContext

    return CellContext(paths=Paths(Path("unused")))


def test_both_stages_run_and_the_report_has_the_columns(tmp_path, fake_backend):
    def score(cell):
        sr = {"bc": 0.6, "act": 0.8, "diffusion": 0.75}[cell.policy] + (0.1 if cell.execution == "first" else 0.0)
        return (min(sr, 1.0) if cell.max_demos is None else 0.3 + cell.max_demos / 300), 0.03

    summary = run_studies("policies", CPU, Paths(tmp_path), fake_backend(score), command="connector-bc study policies")
    assert not summary["failed"] and summary["ran"] == 24 + 2 * 2 * 3 * 3  # 36 new curve cells, m = 108 reused
    written = write_report(tmp_path, names=["policies"])
    assert written["studies"] == ["policies"]
    md = (written["dir"] / "policies.md").read_text()
    assert ("| Connector | Policy (execution) | m | μ_SR | σ_SR | t_bc / t_demo | parameters | train s / epoch | "
            "inference median (ms) | p99 (ms) | worst (ms) | seeds |") in md
    assert "Demos curve for the best two rows at m = 108: ACT (ensemble), Diffusion (n:8)." in md
    assert "hardware" in md
    rows = list(csv.DictReader(open(written["dir"] / "policies.csv")))
    assert {r["m"] for r in rows} == {"10", "25", "50", "108"}
    # an m = 108 cell is in stage 1 and in its curve, and counts once
    assert {r["seeds"] for r in rows} == {"3/3"}
    assert (written["dir"] / "policies.png").stat().st_size > 1000
    # the MSE-vs-success claim is the paper network's: ACT and Diffusion cells stay out of it
    mse = write_report(tmp_path, names=["mse-vs-success"])["dir"] / "mse-vs-success.csv"
    configs = [r["config"] for r in csv.DictReader(open(mse))]
    assert configs and not any(c.startswith(("act", "diffusion")) for c in configs)


def test_when_the_best_two_are_one_network_the_best_other_policy_gets_a_curve_too(tmp_path, fake_backend):
    from connector_bc.experiments.studies import demos_curve_rows

    assert demos_curve_rows(["ACT (ensemble)", "Diffusion (n:8)", "paper FF/FF (first)"]) == [
        "ACT (ensemble)", "Diffusion (n:8)"]
    assert demos_curve_rows(["paper FF/FF (ensemble)", "paper FF/FF (first)", "Diffusion (n:8)", "ACT (ensemble)"]
                            ) == ["paper FF/FF (ensemble)", "paper FF/FF (first)", "Diffusion (n:8)"]

    def score(cell):  # the paper's network ranks first and second, Diffusion third
        sr = {"bc": 0.7, "act": 0.4, "diffusion": 0.6}[cell.policy] + (0.05 if cell.execution is None else 0.0)
        return (sr if cell.max_demos is None else 0.2 + cell.max_demos / 300), 0.03

    summary = run_studies("policies", CPU, Paths(tmp_path), fake_backend(score), command="connector-bc study policies")
    # three curves of 2 connectors x 3 new m x 3 seeds; the two paper rows' new cells are 36 evaluations
    assert not summary["failed"] and summary["ran"] == 24 + 3 * 2 * 3 * 3
    manifest = json.loads((tmp_path / "studies" / "policies.json").read_text())
    assert manifest["derived"]["best_two"] == ["paper FF/FF (first)", "paper FF/FF (ensemble)"]
    assert manifest["derived"]["curve_rows"][2] == "Diffusion (n:8)"
    md = (write_report(tmp_path, names=["policies"])["dir"] / "policies.md").read_text()
    assert "so the best row of another policy also has a demos curve: Diffusion (n:8)." in md


def test_the_execution_study_evaluates_each_seed_model_in_every_mode(tmp_path, fake_backend):
    from connector_bc.experiments.studies import EXECUTION_MODES, TimedCell, _cell_family, estimate_seconds, estimated_cost

    entries = STUDIES["execution"].stages[0](CPU, {"derived": {}})
    assert len(entries) == len(EXECUTION_MODES) * 2 * len(CPU.seeds) == 24
    cells = {(e.role["connector"], e.role["row"], e.cell.seed): e.cell for e in entries}
    hardware = policies_scale(CPU)
    first = cells[("car_door", "first", 0)]
    # the first rows are the paper's cells of every other study (Table IV's, Table II's feedforward row)
    assert first.key == bc_cell(hardware, car_door_108(hardware), 0, history=10, horizon=10).key
    for mode in ("n:2", "n:5", "ensemble"):
        cell = cells[("car_door", mode, 0)]
        assert cell.key != first.key and cell.run_key == first.run_key  # its own result, the same training
        assert cell_from_config(cell.config()).run_key == first.run_key
    assert cells[("car_door", "ensemble", 0)].execution == "ensemble:0.01"
    assert cells[("D", "n:5", 1)].run_key == cells[("D", "first", 1)].run_key != cells[("D", "n:5", 0)].run_key
    # the dry run prices one training per seed and connector, and evaluations for the other modes
    timed = [TimedCell(100.0, 60.0 + 0.5 * 100.0, _cell_family(first), "x"),
             TimedCell(200.0, 60.0 + 0.5 * 200.0, _cell_family(first), "y")]
    seconds, _ = estimate_seconds([e.cell for e in entries], timed)
    trainings = 2 * len(CPU.seeds)
    assert seconds == pytest.approx(24 * 60.0 + trainings * 0.5 * estimated_cost(first))
    # a finished evaluation-only cell (its run trained by another) is no training to fit the rate on
    shared = TimedCell(estimated_cost(first), 30.0, _cell_family(first), "x", shares_training=True)
    assert estimate_seconds([e.cell for e in entries], timed + [shared])[0] == pytest.approx(seconds)

    def score(cell):
        return {"first": 0.5, "n:2": 0.6, "n:5": 0.7, "ensemble:0.01": 0.4}[cell.execution], 0.03

    summary = run_studies("execution", CPU, Paths(tmp_path), fake_backend(score), command="connector-bc study execution")
    assert not summary["failed"] and summary["ran"] == 24
    written = write_report(tmp_path, names=["execution"])
    md = (written["dir"] / "execution.md").read_text()
    assert "| Connector | Policy (execution) | m | μ_SR |" in md and "hardware" in md
    rows = list(csv.DictReader(open(written["dir"] / "execution.csv")))
    assert [r["policy"] for r in rows if r["connector"] == "D"] == list(EXECUTION_MODES)


def test_a_study_stopped_in_its_first_cell_still_has_its_manifest(tmp_path, fake_backend):
    """The manifest is written when a round starts, so `study report` can draw the cells copied or
    reused so far even if the first new cell is stopped."""
    backend = fake_backend()

    def stopped(cells, ctx, on_done):
        raise KeyboardInterrupt

    backend.run = stopped
    with pytest.raises(KeyboardInterrupt):
        run_studies("policies", CPU, Paths(tmp_path), backend, command="connector-bc study policies")
    manifest = json.loads((tmp_path / "studies" / "policies.json").read_text())
    assert manifest["command"] == "connector-bc study policies" and len(manifest["entries"]) == 24
