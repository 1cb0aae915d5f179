import numpy as np
import pytest

from connector_bc.data import schema
from connector_bc.data.store import DemoStore, EpisodeMeta, FailedAttempt, StoreError
from connector_bc.data.synthetic import synthetic_episode, write_synthetic_store


def _meta(i: int, split: str = "train") -> EpisodeMeta:
    return EpisodeMeta("car_door", "car_door", "expert", split, i, (0.001 * i, 0.0, 0.002, 0.01), seed=10 + i)


def test_round_trip(tmp_path):
    rng = np.random.default_rng(0)
    store = DemoStore.create(tmp_path / "s.zarr", image_size=(16, 16))
    episodes = [synthetic_episode(rng, n, 16, e) for e, n in enumerate([5, 9, 3])]
    for i, ep in enumerate(episodes):
        assert store.add_episode(ep, _meta(i, "val" if i == 2 else "train")) == i
    store.add_failed_attempt(FailedAttempt("train", 1, (0, 0, 0, 0), "jammed", 300, 7, "expert", 0))
    store.set_start_poses({"train": np.ones((2, 4)), "val": np.zeros((1, 4)), "test": np.full((3, 4), 2.0)}, {"seed": 3})

    again = DemoStore.open(tmp_path / "s.zarr")
    assert again.n_episodes == 3 and again.n_steps == 17
    np.testing.assert_array_equal(again.episode_ends, [5, 14, 17])
    for i, ep in enumerate(episodes):
        got = again.episode(i)
        for key, col in schema.STEP_KEYS.items():
            assert got[key].dtype == np.dtype(col.dtype)
            np.testing.assert_allclose(got[key], ep[key].astype(col.dtype))
    table = again.episodes_table()
    assert table["split"].tolist() == ["train", "train", "val"]
    assert table["steps"].tolist() == [5, 9, 3]
    assert table["seed"].tolist() == [10, 11, 12]
    np.testing.assert_allclose(table["start_pose"][1], [0.001, 0, 0.002, 0.01])
    assert again.failed_table()["failure"].tolist() == ["jammed"]
    assert again.split_indices("val").tolist() == [2]
    assert again.start_poses()["test"].shape == (3, 4)
    assert again.planner_config() == {"seed": 3}
    assert again.attrs["format_version"] == schema.FORMAT_VERSION


def test_image_chunks_hold_a_few_hundred_frames(tmp_path):
    store = DemoStore.create(tmp_path / "s.zarr", image_size=(96, 96))
    assert store.array("data/image").chunks == (256, 96, 96)
    assert schema.image_chunk_len(224, 224) == 64


def test_rejects_bad_episodes_and_read_only_writes(tmp_path):
    store = write_synthetic_store(tmp_path / "s.zarr", n_train=1, n_val=0, image_size=8)
    ep = synthetic_episode(np.random.default_rng(0), 4, 8)
    with pytest.raises(ValueError, match="image"):
        store.add_episode({**ep, "image": ep["image"][:, :4]}, _meta(0))
    with pytest.raises(ValueError, match="missing keys"):
        store.add_episode({k: v for k, v in ep.items() if k != "time"}, _meta(0))
    with pytest.raises(StoreError, match="read-only"):
        DemoStore.open(tmp_path / "s.zarr").add_episode(ep, _meta(0))
    with pytest.raises(StoreError, match="exists"):
        DemoStore.create(tmp_path / "s.zarr", image_size=(8, 8))
    with pytest.raises(ValueError, match="split"):
        EpisodeMeta("c", "s", "expert", "holdout", 0, (0, 0, 0, 0))


def test_reopen_truncates_an_uncommitted_tail(tmp_path):
    store = write_synthetic_store(tmp_path / "s.zarr", n_train=2, n_val=0, image_size=8)
    n = store.n_steps
    # A writer killed after data and metadata but before episode_ends:
    for key in schema.STEP_KEYS:
        arr = store.array(f"data/{key}")
        arr.resize((n + 7, *arr.shape[1:]))
    store.array("meta/episodes/seed").resize((3,))
    reader = DemoStore.open(tmp_path / "s.zarr")
    assert reader.n_steps == n and len(reader.step_data("image")) == n
    appender = DemoStore.open(tmp_path / "s.zarr", mode="a")
    assert appender.array("data/image").shape[0] == n
    assert appender.array("meta/episodes/seed").shape[0] == 2
    appender.add_episode(synthetic_episode(np.random.default_rng(1), 6, 8), _meta(2))
    assert DemoStore.open(tmp_path / "s.zarr").episode_lengths[-1] == 6


def test_newer_format_version_is_refused(tmp_path):
    store = write_synthetic_store(tmp_path / "s.zarr", n_train=1, n_val=0, image_size=8)
    store._root.attrs["format_version"] = schema.FORMAT_VERSION + 1
    with pytest.raises(StoreError, match="format_version"):
        DemoStore.open(tmp_path / "s.zarr")
