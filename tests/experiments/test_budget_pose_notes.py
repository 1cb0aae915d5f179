"""The budget page says how precisely a pose head sees: its validation RMSE at the selected epoch."""

from connector_bc.experiments.budget_report import _pose_head_notes, selected_pose_rmse


def _cell(seed, best, rmse):
    epochs = [{"epoch": e + 1, "val_mse": 0.1} for e in range(3)]
    if rmse is not None:
        for e in epochs:
            e["val_pose_rmse"] = {"dx_mm": 9.0, "dy_mm": 9.0, "dyaw_deg": 9.0}
        epochs[best - 1]["val_pose_rmse"] = rmse
    return {"seed": seed, "train": {"best_epoch": best, "epochs": epochs}}


def test_the_selected_epochs_rmse_is_reported_per_seed_and_plain_rows_have_none():
    rmse = {"dx_mm": 0.31, "dy_mm": 0.42, "dyaw_deg": 1.5}
    assert selected_pose_rmse(_cell(0, 2, rmse)) == rmse
    assert selected_pose_rmse(_cell(0, 2, None)) is None
    manifest = {"entries": [{"key": "a", "role": {"connector": "D", "row": "hindsight pose input"}},
                            {"key": "b", "role": {"connector": "D", "row": "reference"}}]}
    notes = _pose_head_notes(manifest, {"a": _cell(1, 2, rmse), "b": _cell(1, 3, None)})
    assert notes == ["Pose head of 'hindsight pose input', D: its RMSE on the validation demos at the selected "
                     "epoch (seed 1: dx 0.31 mm, dy 0.42 mm, yaw 1.50°); the oracle rows' σ is per step, this is "
                     "the estimate's error."]
