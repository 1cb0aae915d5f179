import numpy as np
import pytest

from connector_bc.connectors import load_connector
from connector_bc.demos.planner import (
    PlannerConfig,
    ToleranceRegion,
    equidistant_yaws,
    parse_grid,
    plan_start_poses,
)

REGION = ToleranceRegion(lateral_range=0.02, axial_min=0.001, axial_range=0.005, yaw_range=np.radians(10))


def test_paper_grids_by_name_and_numbers():
    assert parse_grid("3,6,6") == parse_grid("paper-108") == parse_grid("3x6x6") == (3, 6, 6)
    assert parse_grid("3,10,10") == (3, 10, 10)
    for grid, n in (("3,6,6", 108), ("3,10,10", 300)):
        poses = plan_start_poses(REGION, PlannerConfig(grid=parse_grid(grid)))
        assert poses.train.shape == (n, 4) and poses.val.shape == (10, 4) and poses.test.shape == (30, 4)
    with pytest.raises(ValueError, match="m_axial"):
        parse_grid("3,6")


def test_grid_is_equidistant_over_the_region_with_axial_first():
    train = plan_start_poses(REGION, PlannerConfig(grid=(3, 6, 6))).train
    for col, n, lo, hi in ((0, 6, -0.01, 0.01), (1, 6, -0.01, 0.01), (2, 3, 0.001, 0.006)):
        values = np.unique(train[:, col].round(12))
        assert len(values) == n
        np.testing.assert_allclose(values, np.linspace(lo, hi, n), atol=1e-12)
    # every (dx, dy, dz) cell exactly once
    assert len({tuple(p) for p in train[:, :3].round(12)}) == 108
    # paired: the 108 yaws are the equidistant set, each used once
    np.testing.assert_allclose(np.sort(train[:, 3]), equidistant_yaws(REGION, 108), atol=1e-12)
    assert np.isclose(train[:, 3].min(), -np.radians(5)) and np.isclose(train[:, 3].max(), np.radians(5))


def test_reproducible_from_the_seed():
    a = plan_start_poses(REGION, PlannerConfig(grid=(3, 6, 6), seed=1))
    b = plan_start_poses(REGION, PlannerConfig(grid=(3, 6, 6), seed=1))
    c = plan_start_poses(REGION, PlannerConfig(grid=(3, 6, 6), seed=2))
    for name in ("train", "val", "test"):
        np.testing.assert_array_equal(getattr(a, name), getattr(b, name))
        assert not np.array_equal(getattr(a, name), getattr(c, name))
    # changing J does not change the validation poses
    d = plan_start_poses(REGION, PlannerConfig(grid=(3, 6, 6), seed=1, n_test=5))
    np.testing.assert_array_equal(a.val, d.val)


def test_val_and_test_are_uniform_in_the_region_and_test_is_disjoint():
    cfg = PlannerConfig(grid=(2, 2, 2), n_val=50, n_test=200, min_separation=0.05)
    poses = plan_start_poses(REGION, cfg)
    for s in (poses.val, poses.test):
        assert np.all(s >= REGION.low - 1e-12) and np.all(s <= REGION.low + REGION.span + 1e-12)
    avoid = np.concatenate([poses.train, poses.val])
    dist = np.abs((poses.test[:, None] - avoid[None]) / REGION.span).max(axis=2)
    assert dist.min() > 0.05


@pytest.mark.parametrize(
    ("mode", "n"), [("paired", 18), ("independent", 18), ("per-cell", 54)]
)
def test_rotation_modes(mode, n):
    poses = plan_start_poses(REGION, PlannerConfig(grid=(2, 3, 3), rotations=mode, rotations_per_cell=3)).train
    assert poses.shape == (n, 4)
    cells = {}
    for p in poses.round(12):
        cells.setdefault(tuple(p[:3]), []).append(p[3])
    assert len(cells) == 18
    per_cell = {len(v) for v in cells.values()}
    assert per_cell == ({3} if mode == "per-cell" else {1})
    if mode == "per-cell":
        assert all(len(set(v)) == 3 for v in cells.values())  # three different yaws per position
        np.testing.assert_allclose(np.sort(poses[:, 3]), equidistant_yaws(REGION, 54), atol=1e-12)
    if mode == "independent":  # not the equidistant set
        assert not np.allclose(np.sort(poses[:, 3]), equidistant_yaws(REGION, 18))


def test_random_training_poses_and_config_errors():
    poses = plan_start_poses(REGION, PlannerConfig(grid=None, demos=25))
    assert poses.train.shape == (25, 4)
    with pytest.raises(ValueError, match="exactly one"):
        PlannerConfig(grid=(3, 6, 6), demos=5)
    with pytest.raises(ValueError, match="rotations"):
        PlannerConfig(rotations="spiral")


def test_reads_the_connector_spec():
    spec = load_connector("car_door")
    region = ToleranceRegion.from_spec(spec)
    assert region.lateral_range == spec.tolerance.lateral_range
    poses = plan_start_poses(spec, PlannerConfig(grid=(3, 6, 6)))
    assert np.abs(poses.train[:, :2]).max() == pytest.approx(spec.tolerance.lateral_range / 2)
    assert PlannerConfig.from_dict(PlannerConfig(grid=(3, 6, 6)).to_dict()) == PlannerConfig(grid=(3, 6, 6))
