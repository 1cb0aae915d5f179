import numpy as np

from connector_bc.data import schema
from connector_bc.data.commands import dataset
from connector_bc.data.synthetic import write_synthetic_store
from connector_bc.data.validate import validate_store


def test_valid_store_passes(tmp_path, capsys):
    write_synthetic_store(tmp_path / "s.zarr", image_size=8)
    report = validate_store(tmp_path / "s.zarr")
    assert report.ok, report.problems
    assert dataset(["validate", str(tmp_path / "s.zarr")], prog="connector-bc dataset") == 0
    assert "OK" in capsys.readouterr().out


def test_uncommitted_tail_is_a_note_not_a_problem(tmp_path):
    store = write_synthetic_store(tmp_path / "s.zarr", image_size=8)
    arr = store.array("data/image")
    arr.resize((arr.shape[0] + 5, 8, 8))
    report = validate_store(tmp_path / "s.zarr")
    assert report.ok and any("data/image" in n and "uncommitted" in n for n in report.notes)


def test_every_problem_is_reported(tmp_path, capsys):
    store = write_synthetic_store(tmp_path / "s.zarr", n_train=3, n_val=1, image_size=8)
    n = store.n_steps
    root = store._root
    root["data/image"].resize((n - 3, 8, 8))  # truncated
    ends = root["meta/episode_ends"][:]
    ends[2] = ends[1]  # not increasing
    root["meta/episode_ends"][:] = ends
    wrench = root["data/wrench"][:]
    del root["data/wrench"]
    root["data"].create_array("wrench", shape=wrench.shape, dtype="float64")  # wrong dtype
    del root["data/action"]  # missing key
    root["meta/episodes/seed"].resize((2,))  # metadata length mismatch
    root.attrs["format_version"] = schema.FORMAT_VERSION + 1  # newer version

    problems = "\n".join(validate_store(tmp_path / "s.zarr").problems)
    assert f"data/image: truncated, {n - 3} steps but meta/episode_ends[-1] = {n}" in problems
    assert f"meta/episode_ends not strictly increasing at index 2: {ends[1]} -> {ends[1]}" in problems
    assert "data/wrench: dtype is float64, expected float32" in problems
    assert "data/action: missing" in problems
    assert "meta/episodes/seed: 2 rows, expected 4 (metadata length mismatch)" in problems
    assert f"attrs.format_version: {schema.FORMAT_VERSION + 1} is newer" in problems

    assert dataset(["validate", str(tmp_path / "s.zarr")], prog="connector-bc dataset") == 1
    out = capsys.readouterr().out
    assert out.count("problem:") >= 6


def test_wrong_shape_and_action_range(tmp_path):
    store = write_synthetic_store(tmp_path / "s.zarr", image_size=8)
    root = store._root
    del root["data/privileged_pose"]
    root["data"].create_array("privileged_pose", shape=(store.n_steps, 3), dtype="float32")
    act = root["data/action"][:]
    act[0, 0] = 3.0
    root["data/action"][:] = act
    problems = validate_store(tmp_path / "s.zarr").problems
    assert any(p.startswith("data/privileged_pose: shape is") for p in problems)
    assert any("data/action: values outside [-1, 1]" in p for p in problems)


def test_not_a_store(tmp_path):
    (tmp_path / "empty").mkdir()
    assert not validate_store(tmp_path / "empty").ok


def test_info_prints_the_summary(tmp_path, capsys):
    store = write_synthetic_store(tmp_path / "s.zarr", n_train=3, n_val=2, image_size=8)
    assert dataset(["info", str(tmp_path / "s.zarr")], prog="connector-bc dataset") == 0
    out = capsys.readouterr().out
    lengths = store.episode_lengths
    assert f"episodes         5  ({lengths.sum()} steps)" in out
    assert f"median {np.median(lengths):g}" in out
    assert "train 3, val 2" in out and "8x8" in out and "failed attempts  0" in out
    assert dataset(["bogus"], prog="connector-bc dataset") == 2
