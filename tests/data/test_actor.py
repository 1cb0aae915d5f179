"""Format 3: the per-step actor column, older stores read as before, the sampler's learn_from."""

from __future__ import annotations

import numpy as np
import pytest
import zarr

from connector_bc.data import schema
from connector_bc.data.dataset import DemoDataset, SamplerConfig
from connector_bc.data.info import summarize_store
from connector_bc.data.store import DemoStore, EpisodeMeta
from connector_bc.data.validate import validate_store


def episode(steps, actor=None, value=0.0):
    data = {"wrench": np.zeros((steps, 6), np.float32), "image": np.zeros((steps, 8, 8), np.uint8),
            "action": np.full((steps, 6), value, np.float32), "time": np.arange(steps) * 0.05,
            "privileged_pose": np.zeros((steps, 4), np.float32)}
    if actor is not None:
        data["actor"] = np.asarray(actor)
    return data


def meta(source="expert", split="train", index=0):
    return EpisodeMeta(connector="car_door", setup="car_door", source=source, split=split, pose_index=index,
                       start_pose=(0.0, 0.0, 0.005, 0.0))


@pytest.fixture
def store(tmp_path):
    s = DemoStore.create(tmp_path / "s.zarr", image_size=(8, 8), attrs={"connector": "car_door"})
    s.set_start_poses({"train": np.zeros((2, 4)), "val": np.zeros((1, 4)), "test": np.zeros((0, 4))}, {})
    s.add_episode(episode(6, value=0.1), meta())
    s.add_episode(episode(4, value=0.2), meta(split="val"))
    actor = ["policy"] * 3 + ["operator"] * 3 + ["policy"] * 2
    s.add_episode(episode(8, actor, value=0.3), meta("intervention", index=-1))
    return s


def test_actor_labels_are_stored_and_counted(store):
    again = DemoStore.open(store.path)
    assert again.format_version == 3
    assert again.episode_actors(2).tolist() == ["policy"] * 3 + ["operator"] * 3 + ["policy"] * 2
    assert set(again.episode_actors(0)) == {"operator"}  # a demo without a column: the operator's
    info = summarize_store(store.path)
    assert info["interventions"] == 1 and info["sources"]["intervention"] == 1
    assert info["actor_steps"] == {"operator": 13, "policy": 5, "intervention_operator": 3, "intervention_policy": 5}
    report = validate_store(store.path, deep=True)
    assert report.ok, report.problems


def test_an_intervention_needs_labels_and_known_actors(store):
    with pytest.raises(ValueError, match="needs data\\['actor'\\]"):
        store.add_episode(episode(3), meta("intervention", index=-1))
    with pytest.raises(ValueError, match="unknown actor 'robot'"):
        store.add_episode(episode(2, ["robot", "policy"]), meta("intervention", index=-1))


def test_a_flipped_actor_label_fails_the_deep_check(store):
    root = zarr.open_group(store.path, mode="r+")
    root["data/actor"][10] = 0  # the intervention's first step: the policy's -> the operator's
    problems = validate_store(store.path, deep=True).problems
    assert [p for p in problems if "actor_checksum mismatch" in p] == [
        "episode 2 (rows 10-17): actor_checksum mismatch: data/actor changed after it was written"]
    assert not any("checksum mismatch: its data" in p for p in problems)  # the step data is intact


def _downgrade_to_v2(path):
    root = zarr.open_group(path, mode="r+")
    del root["data/actor"]
    del root["meta/episodes/actor_checksum"]
    root.attrs["format_version"] = 2


def test_a_v2_store_reads_as_operator_steps_and_upgrades_on_append(tmp_path):
    s = DemoStore.create(tmp_path / "old.zarr", image_size=(8, 8))
    s.set_start_poses({"train": np.zeros((1, 4)), "val": np.zeros((0, 4)), "test": np.zeros((0, 4))}, {})
    s.add_episode(episode(5), meta())
    s.add_episode(episode(3), meta(source="policy", split="test"))  # a run log's rollout
    _downgrade_to_v2(s.path)
    old = DemoStore.open(s.path)
    assert old.format_version == 2
    assert old.actors().tolist() == [schema.OPERATOR] * 5 + [schema.POLICY] * 3
    report = validate_store(s.path, deep=True)
    assert report.ok, report.problems
    assert any("no per-step actor column" in n for n in report.notes)
    up = DemoStore.open(s.path, mode="a")
    assert up.format_version == 3 and up.actors().tolist() == [0] * 5 + [1] * 3
    up.add_episode(episode(2, ["policy", "operator"]), meta("intervention", index=-1))
    report = validate_store(s.path, deep=True)
    assert report.ok, report.problems


def test_sampler_learn_from_operator_masks_the_policy_steps(store):
    cfg = SamplerConfig(history=2, horizon=3, learn_from="operator")
    ds = DemoDataset(store, "train", cfg)
    locations = [ds.sample_location(i) for i in range(len(ds))]
    assert [t for e, t in locations if e == 2] == [3, 4, 5]  # only the operator's steps of the intervention
    assert len(ds) == 6 + 3
    sample = ds[[i for i, (e, t) in enumerate(locations) if (e, t) == (2, 4)][0]]
    assert sample["action.mask"].tolist() == [True, True, False]  # step 6 is the policy's: no label
    everything = DemoDataset(store, "train", SamplerConfig(history=2, horizon=3))
    assert len(everything) == 6 + 8 and everything.sample_weights is None


def test_sampler_weights_the_corrections(store):
    balanced = DemoDataset(store, "train", SamplerConfig(history=2, horizon=3, operator_weight=None))
    w = balanced.sample_weights
    corrected = np.array([(e, t) in {(2, 3), (2, 4), (2, 5)} for e, t in map(balanced.sample_location, range(len(w)))])
    assert np.allclose(w[corrected].sum(), w[~corrected].sum())  # balanced: as much as all other samples
    fixed = DemoDataset(store, "train", SamplerConfig(history=2, horizon=3, operator_weight=4.0))
    assert set(fixed.sample_weights[corrected]) == {4.0} and set(fixed.sample_weights[~corrected]) == {1.0}


def test_max_episodes_counts_demos_not_interventions(store):
    ds = DemoDataset(store, "train", SamplerConfig(history=2, horizon=3, max_episodes=1))
    assert sorted({ds.sample_location(i)[0] for i in range(len(ds))}) == [0, 2]
