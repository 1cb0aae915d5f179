"""Issue 36's extra policy inputs (data/inputs.py): parsed, read from the store as further wrench
channels, refused where the store lacks them, and carried by a checkpoint into the rollout."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest
import torch

from connector_bc.data import keys
from connector_bc.data.augment import AugmentConfig
from connector_bc.data.dataset import DemoDataset, SamplerConfig
from connector_bc.data.inputs import EXTRA_SCALE, extra_dim, parse_inputs
from connector_bc.data.synthetic import SYNTHETIC_MOTION, write_synthetic_store

torch.set_num_threads(1)
MOTION = ("wrench", "image", "motion")
ORACLE = ("wrench", "image", "oracle")


@pytest.fixture(scope="module")
def store(tmp_path_factory):
    return write_synthetic_store(tmp_path_factory.mktemp("d") / "s.zarr", n_train=3, n_val=1, image_size=16,
                                 steps=(12, 20))


def _sample(ds: DemoDataset, episode: int, t: int) -> tuple[int, dict]:
    index = next(i for i in range(len(ds)) if ds.sample_location(i) == (episode, t))
    return index, ds[index]


def test_inputs_parse_to_one_canonical_order_and_refuse_what_is_unknown_or_missing():
    assert parse_inputs("motion, image,wrench,oracle") == ("wrench", "image", "motion", "oracle")
    assert parse_inputs(["wrench", "image"]) == ("wrench", "image")
    assert extra_dim(parse_inputs("wrench,image,motion,oracle")) == 4 + 3
    with pytest.raises(ValueError, match="unknown input 'pose'; known: wrench, image, motion, oracle"):
        parse_inputs("wrench,image,pose")
    with pytest.raises(ValueError, match="image is missing"):
        parse_inputs("wrench,motion")


def test_motion_is_the_tip_displacement_since_the_episode_start_in_mm_and_deg(store):
    config = SamplerConfig(history=4, horizon=2, inputs=MOTION, augment=AugmentConfig(enabled=False))
    ds = DemoDataset(store, "train", config)
    _, early = _sample(ds, 1, 2)  # history t = -1, 0, 1, 2
    _, late = _sample(ds, 1, 9)
    assert early[keys.OBS_WRENCH].shape == (4, 6 + 4)
    per_step = SYNTHETIC_MOTION / EXTRA_SCALE["motion"]  # 0.1, -0.2, -0.1 mm and 0.5° per step
    np.testing.assert_allclose(late[keys.OBS_WRENCH][:, 6:].numpy(), np.outer([6, 7, 8, 9], per_step), atol=1e-4)
    np.testing.assert_allclose(early[keys.OBS_WRENCH][1:, 6:].numpy(), np.outer([0, 1, 2], per_step), atol=1e-4)
    assert torch.all(early[keys.OBS_WRENCH][0] == 0)  # before the start: zero, as the wrench


def test_the_oracle_is_the_true_pose_exactly_or_with_seeded_per_step_noise(store):
    exact = DemoDataset(store, "train", SamplerConfig(history=3, horizon=1, inputs=ORACLE))
    index, sample = _sample(exact, 2, 5)
    pose = store.episode(2)["privileged_pose"][3:6][:, [0, 1, 3]]
    np.testing.assert_allclose(sample[keys.OBS_WRENCH][:, 6:].numpy(), pose / EXTRA_SCALE["oracle"], rtol=1e-6)

    noisy = DemoDataset(store, "train", SamplerConfig(history=3, horizon=1, inputs=ORACLE, oracle_noise=(0.5, 1.0)))
    first, again = noisy[index][keys.OBS_WRENCH][:, 6:], noisy[index][keys.OBS_WRENCH][:, 6:]
    noise = first.numpy() - pose / EXTRA_SCALE["oracle"]
    assert torch.equal(first, again)  # one draw per (seed, epoch, sample)
    assert 0 < np.abs(noise).max() < 5  # σ = 0.5 mm and 1°, in mm and deg units
    noisy.set_epoch(1)
    assert not torch.equal(first, noisy[index][keys.OBS_WRENCH][:, 6:])  # a new epoch, new noise
    with pytest.raises(ValueError, match="two sigmas >= 0"):
        SamplerConfig(inputs=ORACLE, oracle_noise=(-1.0, 1.0))


def test_a_store_without_the_tcp_pose_is_refused_in_one_line(tmp_path):
    old = write_synthetic_store(tmp_path / "old.zarr", n_train=2, n_val=1, image_size=16, steps=(12, 14),
                                tcp_pose=False)
    with pytest.raises(ValueError, match=r"old\.zarr: data/tcp_pose is NaN in some 'train' steps .*motion needs it"):
        DemoDataset(old, "train", SamplerConfig(history=2, horizon=1, inputs=MOTION))
    DemoDataset(old, "train", SamplerConfig(history=2, horizon=1))  # the paper's inputs need no column


def test_a_checkpoint_keeps_its_inputs_and_the_rollout_feeds_them_from_info(tmp_path):
    from connector_bc.policy.presets import get_preset
    from connector_bc.policy.runtime import BCPolicy

    config = dataclasses.replace(get_preset("tiny"), inputs=MOTION)
    torch.manual_seed(0)
    saved = BCPolicy(config)
    saved.save(tmp_path / "best")
    policy = BCPolicy.load(tmp_path / "best")
    assert policy.config.inputs == MOTION and policy.config.oracle_noise == (0.0, 0.0)
    s = config.image_size
    obs = {"image": np.zeros((s, s), np.uint8), "wrench": np.zeros(6, np.float32)}
    policy.reset()
    with pytest.raises(ValueError, match="no 'tcp_pose'"):
        policy.select_action(obs, {})
    policy.reset()
    for t in range(3):
        action = policy.select_action(obs, {"tcp_pose": np.array([1e-3 * t, 0.0, 0.0, 0.0])})
    assert action.shape == (6,) and np.all(np.isfinite(action))
    # the newest history step reads 2 mm of motion along x since the episode's first step
    assert math.isclose(float(policy._wrench[-1, 6]), 2.0, rel_tol=1e-5)
    # a paper-inputs checkpoint leaves the fields out, so older runs load unchanged
    assert "inputs" not in get_preset("tiny").to_dict()
