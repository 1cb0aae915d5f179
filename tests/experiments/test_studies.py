"""The runner: missing cells only, resume after failures, the two-stage history-horizon study."""

import dataclasses
import json

import pytest

from connector_bc.experiments.cells import Paths
from connector_bc.experiments.scales import SCALES
from connector_bc.experiments.studies import best_history, resolve_studies, run_studies

CPU = SCALES["cpu"]


def test_a_rerun_runs_only_the_missing_cells(tmp_path, fake_backend):
    paths = Paths(tmp_path)
    first = fake_backend()
    summary = run_studies("sensor", CPU, paths, first)
    assert summary["ran"] == len(first.ran) == 12 and summary["skipped"] == 0
    assert len(list((tmp_path / "cells").glob("*.json"))) == 12
    again = fake_backend()
    summary = run_studies("sensor", CPU, paths, again)
    assert again.ran == [] and summary["skipped"] == 12
    # heads reuses the 3 feedforward/feedforward cells the sensor study ran
    heads = fake_backend()
    run_studies("heads", CPU, paths, heads)
    assert len(heads.ran) == 9 - 3
    manifest = json.loads((tmp_path / "studies" / "heads.json").read_text())
    assert manifest["complete"] and manifest["cells_done"] == manifest["cells_total"] == 9


def test_failed_cells_are_reported_and_retried(tmp_path, fake_backend):
    paths = Paths(tmp_path)
    flaky = fake_backend(fail=lambda cell: cell.seed == 1)
    summary = run_studies("heads", CPU, paths, flaky)
    assert len(summary["failed"]) == 3 and len(flaky.ran) == 6
    assert not json.loads((tmp_path / "studies" / "heads.json").read_text())["complete"]
    retry = fake_backend()
    run_studies("heads", CPU, paths, retry)
    assert sorted(c.seed for c in retry.ran) == [1, 1, 1]


def _peak_at(k_best):
    def score(cell):
        if cell.horizon == 1:  # the k sweep (and the h = 1 cell of the h sweep, shared)
            return (0.9 if cell.history == k_best else 0.3), 0.03
        return 0.8, 0.03
    return score


@pytest.mark.parametrize("k_best", [3, 7])
def test_history_horizon_second_stage_runs_at_the_best_k(tmp_path, fake_backend, k_best):
    backend = fake_backend(_peak_at(k_best))
    run_studies("history-horizon", CPU, Paths(tmp_path), backend)
    manifest = json.loads((tmp_path / "studies" / "history-horizon.json").read_text())
    assert manifest["derived"]["best_k"] == k_best and manifest["complete"]
    stage2 = [e for e in manifest["entries"] if e["stage"] == 1]
    assert {e["role"]["k"] for e in stage2} == {k_best} and len(stage2) == 15
    # the (best k, h = 1) cells of stage 2 are the stage-1 cells: 15 + 12 distinct cells
    assert len(backend.ran) == 27
    again = run_studies("history-horizon", CPU, Paths(tmp_path), fake_backend(_peak_at(k_best)))
    assert again["ran"] == 0 and again["skipped"] == 27  # each distinct cell counted once, not per round


def test_best_k_ties_go_to_the_longer_history(tmp_path, fake_backend):
    backend = fake_backend(lambda cell: (0.9 if cell.history in (5, 10) else 0.2, 0.03))
    run_studies("history-horizon", CPU, Paths(tmp_path), backend)
    assert json.loads((tmp_path / "studies" / "history-horizon.json").read_text())["derived"]["best_k"] == 10
    assert best_history([], {}, (0,)) is None


def test_an_incomplete_k_sweep_blocks_the_second_stage(tmp_path, fake_backend):
    backend = fake_backend(fail=lambda cell: cell.history == 3 and cell.seed == 0)
    summary = run_studies("history-horizon", CPU, Paths(tmp_path), backend)
    manifest = json.loads((tmp_path / "studies" / "history-horizon.json").read_text())
    assert manifest["blocked"] and not manifest["complete"] and len(summary["failed"]) == 1
    assert all(e["stage"] == 0 for e in manifest["entries"])


def test_dry_run_runs_and_writes_nothing(tmp_path, fake_backend):
    backend = fake_backend()
    run_studies("paper", CPU, Paths(tmp_path), backend, dry_run=True)
    assert backend.ran == [] and not (tmp_path / "cells").exists() and not (tmp_path / "studies").exists()


def test_paper_is_every_study_and_unknown_names_list_the_known():
    assert [s.name for s in resolve_studies("paper")] == ["backbones", "history-horizon", "sensor", "heads", "demos",
                                                         "connectors", "mse-vs-success"]
    with pytest.raises(ValueError, match="known: backbones"):
        resolve_studies("nope")


def test_cell_counts_of_the_must_show_studies_at_cpu_scale(tmp_path, fake_backend):
    counts = {}
    for name in ("history-horizon", "sensor", "heads", "demos"):
        backend = fake_backend()
        run_studies(name, CPU, Paths(tmp_path / name), backend)
        counts[name] = len(backend.ran)
    assert counts == {"history-horizon": 27, "sensor": 12, "heads": 9, "demos": 22}


def test_several_studies_in_one_command_share_rounds(tmp_path, fake_backend):
    assert [s.name for s in resolve_studies("sensor,heads,sensor")] == ["sensor", "heads"]
    backend = fake_backend()
    run_studies("sensor,heads", CPU, Paths(tmp_path), backend)
    assert len(backend.ran) == 12 + 9 - 3
    from connector_bc.cli import main

    assert main(["study", "sensor,nope", "--out", str(tmp_path)]) == 2


def test_a_round_hands_out_the_longest_cells_first(tmp_path, fake_backend):
    backend = fake_backend()
    run_studies("demos", CPU, Paths(tmp_path), backend)
    demos = [c.max_demos or 300 for c in backend.ran if hasattr(c, "max_demos")]
    assert demos == sorted(demos, reverse=True) and demos[:3] == [300, 300, 300]
    assert [c.seed for c in backend.ran[:3]] == [0, 1, 2]  # stable: ties keep the plan's order
    assert backend.ran[-1].kind == "baseline"  # trains nothing, so it fills the end of the round


def test_rows_runs_only_the_matching_rows_and_the_manifest_lists_the_rest(tmp_path, fake_backend):
    backend = fake_backend()
    run_studies("sensor", CPU, Paths(tmp_path), backend, rows=["lstm", "rock*"])
    assert {c.sensor for c in backend.ran} == {"lstm", "rocket"} and len(backend.ran) == 6
    manifest = json.loads((tmp_path / "studies" / "sensor.json").read_text())
    assert manifest["cells_total"] == 12 and manifest["cells_done"] == 6 and not manifest["complete"]


def test_rows_matches_a_curves_x_and_keeps_its_baseline(tmp_path, fake_backend):
    backend = fake_backend()
    run_studies("demos", CPU, Paths(tmp_path), backend, rows=["10", "25"])
    trained = [c for c in backend.ran if hasattr(c, "max_demos")]
    assert sorted({c.max_demos for c in trained}) == [10, 25] and len(trained) == 6
    assert [c.kind for c in backend.ran].count("baseline") == 1


def test_rows_of_the_budget_run_only_the_teachers_those_rows_clone(tmp_path, fake_backend):
    """A budget teacher's own run is needed only beside a row it taught: --rows 'reference' runs
    human-like-2 on every connector the reference runs on (car door, D and A-C), not the spiral or
    the coarse-sight operator."""
    backend = fake_backend()
    run_studies("budget", CPU, Paths(tmp_path), backend, rows=["reference"])
    teachers = [c for c in backend.ran if c.kind == "demonstrator"]
    assert {c.data.demonstrator for c in teachers} == {"human-like-2"} and len(teachers) == 5 * len(CPU.seeds)
    assert {c.inputs for c in backend.ran if c.kind == "bc"} == {"wrench,image"}
    manifest = json.loads((tmp_path / "studies" / "budget.json").read_text())
    assert "J = 100 test trials per cell" in manifest["header"][0]  # the budget's J, not the scale's 30


def test_the_budgets_roi_row_runs_bc_and_its_teacher_in_its_own_twin_and_the_pose_rows_train_a_head(tmp_path, fake_backend):
    backend = fake_backend()
    run_studies("budget", CPU, Paths(tmp_path), backend, rows=["ROI crop 96 px", "hindsight pose input"])
    roi = {c.data.realism for c in backend.ran if c.kind == "bc" and c.pose_head == "off"}
    assert roi == {"hardware:camera.crop=96"}
    teachers = [c for c in backend.ran if c.kind == "demonstrator"]
    assert sorted({c.data.realism for c in teachers}) == ["hardware", "hardware:camera.crop=96"]
    # the reference twin's (pose row) and the ROI twin's, on the car door, D and A-C
    assert len(teachers) == 5 * 2 * len(CPU.seeds)
    assert {c.data.realism for c in backend.ran if c.kind == "bc" and c.pose_head == "input"} == {"hardware"}


def test_the_budgets_candidate_defaults_run_on_a_to_c_beside_the_spiral_and_the_other_rows_do_not(tmp_path, fake_backend):
    """Issue 37: a default must hold on every Table IV connector, so the candidate rows also run on
    A-C (the sets D's rows use), each with its teacher; ``--rows spiral`` runs the blind search
    alone on every connector's poses."""
    from connector_bc.experiments.budget import BUDGET_ROWS, CANDIDATE_CONNECTORS
    from connector_bc.experiments.studies import STUDIES

    entries = STUDIES["budget"].stages[0](CPU, {"derived": {}})
    on_a = {e.role.get("row") for e in entries if e.role["connector"] == "A" and "row" in e.role}
    assert on_a == {r.label for r in BUDGET_ROWS if r.connectors == CANDIDATE_CONNECTORS} == {
        "reference", "hindsight pose input", "ROI crop 96 px", "ROI crop + pose input", "300 demos",
        "300 demos + epoch by success"}
    a_cells = [e.cell for e in entries if e.role["connector"] == "A"
               and e.role.get("row") not in (None, "300 demos", "300 demos + epoch by success")]
    d_cells = [e.cell for e in entries if e.role["connector"] == "D" and e.role.get("row") == "reference"]
    assert {(c.data.setup, c.data.grid, c.data.val) for c in a_cells} == {
        (d.data.setup, d.data.grid, d.data.val) for d in d_cells}
    backend = fake_backend()
    run_studies("budget", CPU, Paths(tmp_path), backend, rows=["spiral"])
    assert {c.kind for c in backend.ran} == {"demonstrator"} and {c.data.demonstrator for c in backend.ran} == {"spiral"}
    assert sorted({c.data.connector for c in backend.ran}) == sorted(CANDIDATE_CONNECTORS)


def test_the_budgets_data_and_selection_rows_change_one_field_of_the_reference():
    """Issue 37's data and selection rows. BC on the scale's 300-demo set (Tables II-III's grid and
    validation demos) is evaluated on the reference's fresh poses, and its teacher's run is the
    reference's own (the teacher does not depend on the grid), so it adds BC cells only. The
    selection row is the reference's cell with the epoch picked by success in the twin."""
    from connector_bc.experiments.budget import BudgetRow
    from connector_bc.experiments.studies import STUDIES

    entries = STUDIES["budget"].stages[0](CPU, {"derived": {}})
    bc = _budget_bc_cells(entries)
    for connector in ("car_door", "D"):
        more, reference = bc[(connector, "300 demos", 0)], bc[(connector, "reference", 0)]
        assert (more.data.grid, more.data.val) == (CPU.grid_300, CPU.val_300) == ("3,10,10", 30)
        assert more.data == dataclasses.replace(reference.data, grid=more.data.grid, val=more.data.val)
        assert (more.trials, more.eval_poses, more.epochs) == (reference.trials, reference.eval_poses, reference.epochs)
    by_success = bc[("D", "epoch by success", 0)]
    assert by_success == dataclasses.replace(bc[("D", "reference", 0)], select_by="sim-success")
    assert bc[("D", "300 demos + epoch by success", 0)] == dataclasses.replace(bc[("D", "300 demos", 0)],
                                                                             select_by="sim-success")
    assert bc[("D", "300 demos + pose input", 0)] == dataclasses.replace(bc[("D", "300 demos", 0)], pose_head="input")
    assert bc[("car_door", "300 demos + epoch by success", 0)].select_by == "sim-success"
    act, more = bc[("car_door", "ACT on 300 demos", 0)], bc[("car_door", "300 demos", 0)]
    assert (act.policy, act.execution, act.head) == ("act", "ensemble:0.01", None)  # the policies study's ACT row
    assert (act.data, act.trials, act.eval_poses, act.history) == (more.data, more.trials, more.eval_poses, 10)
    assert ("D", "ACT on 300 demos", 0) not in bc
    teachers = [e.cell for e in entries if "teacher" in e.role and e.role["teacher"] == "human-like-2"]
    assert {c.data.grid for c in teachers} == {CPU.grid_108}
    with pytest.raises(ValueError, match="demos 200; known: 108, 300"):
        BudgetRow("x", "data", demos=200)
    with pytest.raises(ValueError, match="cannot hold a comma"):
        BudgetRow("300 demos, ACT", "beyond BC")


def test_rows_at_a_connector_runs_a_budget_row_on_that_connector_alone(tmp_path, fake_backend):
    """``--rows 'ROI crop + pose input@D'``: the row's BC cells and its teacher on D only."""
    backend = fake_backend()
    run_studies("budget", CPU, Paths(tmp_path), backend, rows=["ROI crop + pose input@D"])
    assert {c.data.connector for c in backend.ran} == {"D"}
    bc = [c for c in backend.ran if c.kind == "bc"]
    assert {(c.pose_head, c.data.realism) for c in bc} == {("input", "hardware:camera.crop=96")}
    assert len(bc) == len(CPU.seeds) and {c.seed for c in bc} == set(CPU.seeds)
    backend = fake_backend()
    run_studies("budget", CPU, Paths(tmp_path / "b"), backend, rows=["reference@[AB]"])
    assert sorted({c.data.connector for c in backend.ran}) == ["A", "B"]


def test_the_budget_page_pairs_each_row_with_the_spiral_on_the_same_poses():
    from connector_bc.experiments.budget_report import budget_rows

    def result(key, seed, wins):
        episodes = [{"success": bool(w), "steps": 100, "start_pose": {"x": i}} for i, w in enumerate(wins)]
        return key, {"seed": seed, "eval": {"success_rate": sum(wins) / len(wins), "successes": sum(wins),
                                            "trials": len(wins), "episodes": episodes,
                                            "failures": {"timeout": len(wins) - sum(wins)}}}

    entries = [{"key": "bc", "role": {"row": "reference", "axis": "reference", "connector": "A"}},
               {"key": "spiral", "role": {"teacher": "spiral", "connector": "A", "rows": []}}]
    results = dict([result("bc", 0, [1, 0, 0, 0]), result("spiral", 0, [1, 1, 1, 1])])
    (row,) = budget_rows({"entries": entries, "scale": {"seeds": [0]}}, results)
    assert row["vs_spiral"].delta_points == -75.0 and row["gap"] is None


def test_the_pretrained_studys_cpu_preset_row_is_the_budgets_reference_cell():
    """Issue 38: one cell serves both studies, on the same fresh poses; on a CPU the Lite0 rows
    are the frozen ones, at 224 px; the paper scale adds the fine-tuned rows."""
    from connector_bc.experiments.studies import STUDIES

    def cells(study, scale):
        return [(e.role, e.cell) for e in STUDIES[study].stages[0](scale, {"derived": {}})]

    pretrained = cells("pretrained", CPU)
    reference = {c.key for role, c in cells("budget", CPU) if role.get("row") == "reference"}
    assert {c.key for role, c in pretrained if role["row"] == "cpu preset"} <= reference and len(reference) == 5 * 3
    pose_input = {c.key for role, c in cells("budget", CPU) if role.get("row") == "hindsight pose input"
                  and role["connector"] in ("car_door", "D")}
    assert {c.key for role, c in pretrained if role["row"] == "budget's best: pose head input"} == pose_input
    lite0 = [c for role, c in pretrained if role["row"] not in ("cpu preset", "budget's best: pose head input")]
    assert {(c.vision, c.frozen, c.data.image_size, c.eval_poses, c.trials) for c in lite0} == {
        ("efficientnet_lite0", True, 224, "fresh", 100)}
    assert {c.pretrained for c in lite0} == {"IMAGENET", None} and len(lite0) == 2 * 2 * 3
    paper = {role["row"] for role, _ in cells("pretrained", SCALES["paper"])}
    assert "Lite0 ImageNet fine-tuned" in paper and len(paper) == 7


def test_rows_still_counts_the_done_cells_of_the_other_rows(tmp_path, fake_backend):
    run_studies("heads", CPU, Paths(tmp_path), fake_backend())  # its feedforward row is the sensor study's
    backend = fake_backend()
    run_studies("sensor", CPU, Paths(tmp_path), backend, rows=["lstm"])
    assert {c.sensor for c in backend.ran} == {"lstm"}
    manifest = json.loads((tmp_path / "studies" / "sensor.json").read_text())
    assert manifest["cells_done"] == 3 + 3 and manifest["cells_total"] == 12


def test_a_dry_run_estimates_the_missing_cells_from_the_finished_ones(tmp_path, fake_backend, capsys):
    from connector_bc.experiments.studies import _timed_cells, estimate_seconds, estimated_cost, plan_round

    paths = Paths(tmp_path)
    # the demos curve at m = 10 and 300: its finished cells took 60 s + 0.5 s per cost unit
    run_studies("demos", CPU, paths, fake_backend(), rows=["10", "300"])
    for path in paths.cells.glob("*.json"):
        result = json.loads(path.read_text())
        cost = None if result["kind"] == "baseline" else \
            (result["config"]["max_demos"] or 300) * result["config"]["epochs"] * (1 + result["config"]["history"] / 10)
        result["timing"]["total_s"] = 30.0 if cost is None else 60.0 + 0.5 * cost
        path.write_text(json.dumps(result))
    timed = _timed_cells(paths)
    assert len(timed) == 7 and sum(t.cost is None for t in timed) == 1
    missing = [c for c in (e.cell for e in plan_round([_state("demos")], CPU, {}, 0))
               if not paths.result(c.key).is_file()]
    seconds, how = estimate_seconds(missing, timed)
    trained = [c for c in missing if c.kind == "bc"]
    assert seconds == pytest.approx(sum(60.0 + 0.5 * estimated_cost(c) for c in trained))
    assert "6 trained cells of bc small_cnn 96px: 60 s + 0.500 s per cost unit" in how
    # nothing finished yet: the cells are left out, and the text says so
    assert estimate_seconds(missing, []) == (0.0, f"{len(trained)} trained cells left out: none has finished")
    run_studies("demos", CPU, paths, fake_backend(), dry_run=True)
    assert "estimate: about" in capsys.readouterr().err


def test_the_estimate_prices_a_backbone_from_its_own_finished_cells_and_names_the_unmeasured(tmp_path):
    from connector_bc.experiments.studies import TimedCell, _cell_family, estimate_seconds, estimated_cost, plan_round

    cells = [e.cell for e in plan_round([_state("backbones")], CPU, {}, 0)]
    small = [c for c in cells if c.vision == "small_cnn"]
    resnet = [c for c in cells if c.vision == "resnet18"]
    squeeze = [c for c in cells if c.vision == "squeezenet1_1"]
    assert len(small) >= 2 and len(resnet) == 3 and len(squeeze) == 3
    # the small CNN's cells took 0.5 s per cost unit (with two costs, so the fit has a slope);
    # one resnet18 cell took 8x its small-CNN price
    timed = [TimedCell(100.0, 50.0, _cell_family(small[0])), TimedCell(200.0, 100.0, _cell_family(small[0])),
             TimedCell(estimated_cost(resnet[0]), 8 * 0.5 * estimated_cost(resnet[0]), _cell_family(resnet[0]))]
    seconds, how = estimate_seconds(resnet[1:] + squeeze, timed)
    assert seconds == pytest.approx(sum(8 * 0.5 * estimated_cost(c) for c in resnet[1:])
                                    + sum(0.5 * estimated_cost(c) for c in squeeze))
    assert "measured per family: bc resnet18 64px 8.00x" in how
    assert "none has finished (measure one first): bc squeezenet1_1 64px (3 cells)" in how


def _state(name):
    from connector_bc.experiments.studies import StudyState

    return StudyState(resolve_studies(name)[0])


def test_an_own_rollout_rows_cell_starts_from_the_plain_pose_input_rows_trained_run():
    """The own-rollout rows share their base training with ``hindsight pose input`` (one run a seed),
    and at its defaults no own-rollout field enters a key, so the plain row keeps its committed key."""
    from connector_bc.experiments.studies import STUDIES

    bc = _budget_bc_cells(STUDIES["budget"].stages[0](CPU, {"derived": {}}))
    plain = bc[("D", "hindsight pose input", 1)]
    for row in ("hindsight pose input + own rollouts", "pose head alone on own rollouts + spiral-found socket"):
        own = bc[("D", row, 1)]
        assert own.key != plain.key and own.self_label_base().run_key == plain.run_key
    assert plain.self_label_base() == plain and not set(plain.SELF_LABEL_FIELDS) & set(plain.config())


def _budget_bc_cells(entries):
    """The budget's BC cells by (connector, row, seed)."""
    return {(e.role["connector"], e.role["row"], e.cell.seed): e.cell for e in entries if "row" in e.role}
