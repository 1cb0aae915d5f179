"""Export -> import round trip of the LeRobot v3.0 format (data/lerobot.py). LeRobot itself reads
the export in scripts/check_lerobot.sh, outside CI (it needs Python >= 3.12)."""

import json

import numpy as np
import pyarrow.parquet as pq
import pytest

from connector_bc.cli import main
from connector_bc.data import schema
from connector_bc.data.lerobot import CAMERA, STATE, WRENCH, LeRobotFormatError, export_lerobot, import_lerobot
from connector_bc.data.store import DemoStore, FailedAttempt
from connector_bc.data.synthetic import write_synthetic_store


@pytest.fixture
def store(tmp_path):
    s = write_synthetic_store(tmp_path / "s.zarr", n_train=3, n_val=2, image_size=24, steps=(8, 16))
    DemoStore.open(s.path, mode="a").add_failed_attempt(
        FailedAttempt("train", 1, (1e-3, 0.0, 2e-3, 0.01), "jammed", 300, 7, "expert", 0))
    return DemoStore.open(s.path)


def test_round_trip_gives_back_every_array_and_field(store, tmp_path):
    summary = export_lerobot(store.path, tmp_path / "lr")
    assert (summary.episodes, summary.frames, summary.fps) == (5, store.n_steps, 20)
    back_summary = import_lerobot(tmp_path / "lr", tmp_path / "back.zarr")
    assert back_summary.checksums_matched == back_summary.checksums_known == 5  # the video is lossless
    back = DemoStore.open(tmp_path / "back.zarr")
    np.testing.assert_array_equal(back.episode_ends, store.episode_ends)
    assert back.image_size == store.image_size
    for key, col in schema.STEP_KEYS.items():
        got, want = back.step_data(key), store.step_data(key)
        assert got.dtype == np.dtype(col.dtype), key
        np.testing.assert_array_equal(got, want, err_msg=key)
    for name, want in store.episodes_table().items():
        np.testing.assert_array_equal(back.episodes_table()[name], want, err_msg=name)
    for name, want in store.failed_table().items():
        np.testing.assert_array_equal(back.failed_table()[name], want, err_msg=name)
    for name, want in store.start_poses().items():
        np.testing.assert_array_equal(back.start_poses()[name], want, err_msg=name)
    assert back.planner_config() == store.planner_config()
    attrs = back.attrs
    assert attrs.pop("imported_from")["format"] == "lerobot"
    assert attrs == store.attrs


def test_export_has_lerobot_v3_layout_and_values(store, tmp_path):
    export_lerobot(store.path, tmp_path / "lr")
    root = tmp_path / "lr"
    info = json.loads((root / "meta/info.json").read_text())
    assert info["codebase_version"] == "v3.0"
    assert (info["total_episodes"], info["total_frames"], info["total_tasks"]) == (5, store.n_steps, 1)
    assert info["features"][CAMERA]["dtype"] == "video" and info["features"][CAMERA]["shape"] == [24, 24, 3]
    assert info["splits"] == {"train": "0:3", "val": "3:5"}
    data = pq.read_table(root / "data/chunk-000/file-000.parquet")
    assert data.num_rows == store.n_steps
    assert pq.ParquetFile(root / "data/chunk-000/file-000.parquet").num_row_groups == 5  # one per episode
    wrench = np.stack(data.column(WRENCH).to_pylist())
    np.testing.assert_array_equal(wrench, store.step_data("wrench"))
    np.testing.assert_array_equal(np.stack(data.column(STATE).to_pylist()), wrench)
    np.testing.assert_array_equal(data.column("index").to_pylist(), np.arange(store.n_steps))
    episodes = pq.read_table(root / "meta/episodes/chunk-000/file-000.parquet").to_pylist()
    ends = store.episode_ends
    assert [e["dataset_to_index"] for e in episodes] == ends.tolist()
    assert [e["length"] for e in episodes] == store.episode_lengths.tolist()
    assert episodes[1][f"videos/{CAMERA}/from_timestamp"] == pytest.approx(ends[0] / 20)
    assert [e["connector_bc/split"] for e in episodes] == ["train"] * 3 + ["val"] * 2
    tasks = pq.read_table(root / "meta/tasks.parquet")
    assert tasks.to_pydict() == {"task_index": [0], "task": ["insert the synthetic connector"]}
    assert json.loads(tasks.schema.metadata[b"pandas"])["index_columns"] == ["task"]  # LeRobot's tasks.index
    stats = json.loads((root / "meta/stats.json").read_text())
    np.testing.assert_allclose(stats[WRENCH]["mean"], store.step_data("wrench").mean(0), rtol=1e-5, atol=1e-6)
    np.testing.assert_allclose(stats["action"]["max"], store.step_data("action").max(0))
    assert np.array(stats[CAMERA]["mean"]).shape == (3, 1, 1)
    assert stats[CAMERA]["count"] == [store.n_steps]


def test_import_of_an_unmapped_feature_is_one_clear_error(store, tmp_path):
    export_lerobot(store.path, tmp_path / "lr")
    info_path = tmp_path / "lr/meta/info.json"
    info = json.loads(info_path.read_text())
    info["features"]["observation.joint_positions"] = {"dtype": "float32", "shape": [6], "names": None}
    info_path.write_text(json.dumps(info))
    with pytest.raises(LeRobotFormatError, match=r"features\.observation\.joint_positions = .*no field of a "
                                                 r"connector-bc store maps to it"):
        import_lerobot(tmp_path / "lr", tmp_path / "back.zarr")
    assert not (tmp_path / "back.zarr").exists()


def test_import_without_our_extras_fills_defaults(store, tmp_path):
    """A dataset recorded by LeRobot has none of our connector_bc/* columns nor meta/connector_bc.json."""
    export_lerobot(store.path, tmp_path / "lr")
    (tmp_path / "lr/meta/connector_bc.json").unlink()
    ep_path = tmp_path / "lr/meta/episodes/chunk-000/file-000.parquet"
    table = pq.read_table(ep_path)
    pq.write_table(table.select([c for c in table.column_names if not c.startswith("connector_bc/")]), ep_path)
    done = import_lerobot(tmp_path / "lr", tmp_path / "back.zarr", connector="car_door", setup="car_door")
    assert done.checksums_known == 0
    back = DemoStore.open(tmp_path / "back.zarr")
    np.testing.assert_array_equal(back.step_data("image"), store.step_data("image"))
    table = back.episodes_table()
    assert set(table["connector"]) == {"car_door"} and set(table["source"]) == {"spacemouse"}
    assert back.attrs["control_hz"] == 20


def test_cli_export_import(store, tmp_path, capsys):
    assert main(["dataset", "export", str(store.path), "--format", "lerobot", "--out", str(tmp_path / "lr")]) == 0
    assert main(["dataset", "import", str(tmp_path / "lr"), "--format", "lerobot", "--out",
                 str(tmp_path / "back.zarr")]) == 0
    out = capsys.readouterr().out
    assert "5 episodes" in out and "5/5 episode checksums equal" in out
    assert main(["dataset", "export", str(store.path), "--out", str(tmp_path / "lr")]) == 2
    assert "already exists" in capsys.readouterr().err
