"""The pose head on hindsight labels (data/hindsight.py, policy/pose_head.py): the labels are the
offset from the demo's last TCP pose, only successful episodes are labelled, the head trains with
the action loss, its ``input`` estimate reaches the action head detached, and a checkpoint keeps it."""

from __future__ import annotations

import dataclasses
import json
import math

import numpy as np
import pytest
import torch

from connector_bc.data import keys
from connector_bc.data.dataset import DemoDataset, SamplerConfig
from connector_bc.data.hindsight import episode_labels, store_labels
from connector_bc.data.synthetic import SYNTHETIC_MOTION, write_synthetic_store
from connector_bc.policy.model import PolicyNetwork
from connector_bc.policy.presets import get_preset


@pytest.fixture(scope="module")
def store(tmp_path_factory):
    return write_synthetic_store(tmp_path_factory.mktemp("d") / "s.zarr", n_train=3, n_val=1, image_size=32,
                                 steps=(12, 20))


def test_labels_are_the_offset_from_the_last_tcp_pose_in_mm_and_deg_with_yaw_wrapped():
    tcp = np.array([[0.002, -0.001, 0.05, math.pi - 0.01], [0.001, 0.0, 0.02, -math.pi + 0.01],
                    [0.0005, 0.0005, 0.0, -math.pi + 0.02]])
    labels = episode_labels(tcp)
    np.testing.assert_allclose(labels[-1], 0.0, atol=1e-6)
    np.testing.assert_allclose(labels[0, :2], [1.5, -1.5], rtol=1e-5)
    assert math.isclose(float(labels[0, 2]), -math.degrees(0.03), rel_tol=1e-4)  # across ±pi: -1.7°, not 358°


def test_only_successful_episodes_are_labelled():
    tcp = np.zeros((7, 4))
    tcp[:, 0] = np.arange(7) * 1e-3
    labels, valid = store_labels(tcp, np.array([3, 7]), np.array([False, True]))
    assert valid.tolist() == [False] * 3 + [True] * 4
    np.testing.assert_allclose(labels[3:, 0], [-3, -2, -1, 0], atol=1e-5)


def test_a_found_socket_labels_a_failed_episode_from_there():
    tcp = np.zeros((6, 4))
    tcp[:, 0] = np.arange(6) * 1e-3
    socket = np.full((6, 4), np.nan)
    socket[3:] = [0.010, 0.0, 0.0, 0.0]  # the second episode failed; the spiral found the socket at x = 10 mm
    labels, valid = store_labels(tcp, np.array([3, 6]), np.array([False, False]), socket)
    assert valid.tolist() == [False] * 3 + [True] * 3
    np.testing.assert_allclose(labels[3:, 0], [-7, -6, -5], atol=1e-5)


def test_the_sampler_gives_the_current_steps_label_beside_an_unchanged_observation(store):
    plain = DemoDataset(store, "train", SamplerConfig(history=3, horizon=2))
    with_pose = DemoDataset(store, "train", SamplerConfig(history=3, horizon=2, hindsight=True))
    index = next(i for i in range(len(plain)) if plain.sample_location(i) == (1, 4))
    sample = with_pose[index]
    assert torch.equal(sample[keys.OBS_WRENCH], plain[index][keys.OBS_WRENCH])
    length = store.episode_slice(1).stop - store.episode_slice(1).start
    expected = (4 - (length - 1)) * SYNTHETIC_MOTION[[0, 1, 3]] / np.array([1e-3, 1e-3, math.radians(1.0)])
    np.testing.assert_allclose(sample[keys.POSE].numpy(), expected, rtol=1e-4, atol=1e-4)
    assert bool(sample[keys.POSE_MASK]) and keys.POSE not in plain[index]


@pytest.mark.parametrize("mode", ["aux", "input", "label"])
def test_the_head_adds_its_loss_and_only_input_mode_feeds_the_action_head(mode):
    config = dataclasses.replace(get_preset("tiny"), pose_head=mode)
    torch.manual_seed(0)
    net = PolicyNetwork(config)
    plain = PolicyNetwork(get_preset("tiny"))
    assert net.feature_dim == plain.feature_dim + (3 if mode in ("input", "label") else 0)
    images, wrench = net.example_inputs(4)
    target, pose = torch.zeros(4, config.horizon, 6), torch.ones(4, 3)
    loss, metrics = net.training_loss(images, wrench, target, None, pose=pose, pose_mask=torch.ones(4, dtype=torch.bool))
    action_only, _ = net.validation_loss(images, wrench, target, None)
    assert {"pose_mse", "pose_rmse/dx_mm", "pose_rmse/dyaw_deg"} <= set(metrics)
    if mode != "label":  # label mode's action term reads noisy labels in training, the estimate in validation
        assert math.isclose(float(loss.detach()), float(action_only.detach()) + 0.1 * metrics["pose_mse"], rel_tol=1e-5)
    # the action loss alone never moves the head: in input mode its estimate enters detached
    net.zero_grad()
    action_only.backward()
    assert all(p.grad is None or torch.all(p.grad == 0) for p in net.pose.parameters())


def test_label_mode_feeds_noisy_labels_in_training_and_the_estimate_otherwise():
    from connector_bc.policy.pose_head import action_head_pose

    config = dataclasses.replace(get_preset("tiny"), pose_head="label", pose_noise=(0.5, 1.0))
    estimate, label = torch.zeros(2000, 3), torch.full((2000, 3), 2.0)
    torch.manual_seed(0)
    fed = action_head_pose(config, estimate, label, torch.ones(2000, dtype=torch.bool))
    assert torch.allclose(fed.mean(0), label[0], atol=0.1)
    assert torch.allclose(fed.std(0), torch.tensor([0.5, 0.5, 1.0]), atol=0.05)
    masked = action_head_pose(config, estimate, label, torch.zeros(2000, dtype=torch.bool))
    assert torch.equal(masked, estimate) and action_head_pose(config, estimate, None, None) is estimate
    assert "pose_noise" in config.to_dict() and "pose_noise" not in dataclasses.replace(config, pose_head="input").to_dict()


def test_a_pose_override_replaces_the_estimate_the_action_head_reads_and_nothing_else():
    """scripts/pose_source_probe.py runs a pose-input policy on the twin's true pose: the override
    reaches the action head in the estimate's place; the estimate itself and the vision are unchanged."""
    config = dataclasses.replace(get_preset("tiny"), pose_head="input")
    torch.manual_seed(0)
    net = PolicyNetwork(config).eval()
    images, wrench = net.example_inputs(2)
    with torch.no_grad():
        x, estimate = net.features_and_pose(images, wrench)
        net.pose_override = estimate.clone()
        same, _ = net.features_and_pose(images, wrench)
        net.pose_override = estimate + 5.0
        moved, moved_estimate = net.features_and_pose(images, wrench)
        net.pose_override = None
    assert torch.allclose(same, x) and torch.allclose(moved_estimate, estimate)
    assert torch.allclose(moved[:, -3:], estimate + 5.0) and torch.allclose(moved[:, :-3], x[:, :-3])


def test_an_unknown_mode_or_another_kind_is_refused():
    with pytest.raises(ValueError, match="--pose-head both: known: off, aux, input, label"):
        dataclasses.replace(get_preset("tiny"), pose_head="both")
    with pytest.raises(ValueError, match="--pose-head aux: for --policy bc only, not act"):
        dataclasses.replace(get_preset("tiny", kind="act"), pose_head="aux")
    assert "pose_head" not in get_preset("tiny").to_dict()  # the paper's checkpoints are unchanged


def test_a_run_logs_the_heads_validation_rmse_and_its_checkpoint_acts(store, tmp_path):
    from connector_bc.policy.runtime import load_policy
    from connector_bc.training.config import TrainConfig
    from connector_bc.training.trainer import train_run

    cfg = TrainConfig(data=store.path, out=tmp_path / "r", preset="tiny", trials=0, progress=False, threads=1,
                      pose_head="input", epochs=2)
    summary = train_run(cfg.check(), 0, tmp_path / "r")
    rmse = summary["val_pose_rmse"]
    assert set(rmse) == {"dx_mm", "dy_mm", "dyaw_deg"} and all(math.isfinite(v) and v > 0 for v in rmse.values())
    assert json.loads((tmp_path / "r" / "train_config.json").read_text())["policy"]["pose_head"] == "input"
    policy = load_policy(tmp_path / "r")
    assert policy.config.pose_head == "input"
    s = policy.config.image_size
    action = policy.select_action({"image": np.zeros((s, s), np.uint8), "wrench": np.zeros(6, np.float32)})
    assert action.shape == (6,) and np.all(np.isfinite(action))
    with pytest.raises(ValueError, match="--pose-weight 0.5: only with --pose-head aux, input or label"):
        TrainConfig(data=store.path, out=tmp_path / "x", pose_weight=0.5).check()


def test_the_policys_own_rollouts_are_pose_labels_and_never_action_labels(tmp_path):
    from connector_bc.data.store import EpisodeMeta
    from connector_bc.data.synthetic import synthetic_episode

    store = write_synthetic_store(tmp_path / "s.zarr", n_train=2, n_val=1, image_size=32, steps=(12, 16))
    demos = DemoDataset(store, "train", SamplerConfig(history=3, horizon=2, hindsight=True))
    rollout = synthetic_episode(np.random.default_rng(5), 14, 32, episode=3)
    store.add_episode(rollout, EpisodeMeta("synthetic", "none", "policy", "train", -1, (0.0,) * 4, success=True,
                                           seed=9))
    mixed = DemoDataset(store, "train", SamplerConfig(history=3, horizon=2, hindsight=True, learn_from="operator"))
    rows = [i for i in range(len(mixed)) if mixed.sample_location(i)[0] == 3]
    assert len(rows) == len(rollout["action"])  # every step of it, though no operator drove it
    assert all(not mixed[i][keys.ACTION_MASK].any() and bool(mixed[i][keys.POSE_MASK]) for i in rows)
    np.testing.assert_array_equal(mixed.stats.wrench_mean, demos.stats.wrench_mean)  # the demos' statistics
    one = DemoDataset(store, "train", SamplerConfig(history=3, horizon=2, hindsight=True, max_episodes=1))
    assert {one.sample_location(i)[0] for i in range(len(one))} == {0, 3}  # max_episodes counts demos only
    plain = DemoDataset(store, "train", SamplerConfig(history=3, horizon=2))
    assert 3 not in {plain.sample_location(i)[0] for i in range(len(plain))}  # no pose head: no use for it


def test_a_fine_tune_of_the_pose_head_alone_moves_no_other_weight(store, tmp_path):
    from connector_bc.policy.runtime import load_policy
    from connector_bc.training.config import TrainConfig
    from connector_bc.training.trainer import train_run

    base = TrainConfig(data=store.path, out=tmp_path / "b", preset="tiny", trials=0, progress=False, threads=1,
                       pose_head="input", epochs=1).check()
    train_run(base, 0, tmp_path / "b")
    tuned = TrainConfig(data=store.path, out=tmp_path / "t", trials=0, progress=False, threads=1, epochs=1,
                        base_run=tmp_path / "b", init="base", train_only="pose-head").check()
    train_run(tuned, 0, tmp_path / "t")
    before, after = (load_policy(tmp_path / d).network.state_dict() for d in ("b", "t"))
    moved = {name for name in before if not torch.equal(before[name], after[name])}
    assert moved and all(name.startswith("pose.") for name in moved)
    with pytest.raises(ValueError, match="--train-only pose-head: only with --init base"):
        TrainConfig(data=store.path, out=tmp_path / "x", train_only="pose-head").check()
