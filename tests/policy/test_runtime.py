"""BCPolicy: history buffer, receding horizon, loss over the sampler batch layout."""

from __future__ import annotations

import numpy as np
import pytest
import torch

from connector_bc.policy.heads import HeadConfig
from connector_bc.policy.presets import get_preset
from connector_bc.policy.runtime import ACTION, ACTION_MASK, OBS_IMAGES, OBS_MASK, OBS_WRENCH, BCPolicy, NormStats

STATS = NormStats(wrench_mean=(0, 0, -2, 0, 0, 0), wrench_std=(1, 1, 3, 1e-3, 1e-3, 1e-3), image_mean=100, image_std=50)


def _obs(rng: np.random.Generator, size: int = 32) -> dict:
    return {
        "image": rng.integers(0, 256, (size, size), dtype=np.uint8),
        "wrench": (rng.normal(size=6) * (1, 1, 3, 1e-3, 1e-3, 1e-3)).astype(np.float32),
    }


@pytest.fixture
def policy() -> BCPolicy:
    torch.manual_seed(0)
    cfg = get_preset("tiny", history=3, horizon=4)
    return BCPolicy(cfg, STATS)


class _Spy:
    """Records the network's inputs."""

    def __init__(self, policy: BCPolicy) -> None:
        self.calls: list[tuple[torch.Tensor, torch.Tensor, torch.Tensor]] = []
        policy.network.register_forward_hook(lambda m, args, out: self.calls.append((*[a.clone() for a in args], out.clone())))


def test_select_action_is_first_action_clipped(policy):
    spy = _Spy(policy)
    with torch.no_grad():
        policy.network.head.net[-1].bias.fill_(5.0)  # saturate: the clip must show
    action = policy.select_action(_obs(np.random.default_rng(0)), info={"ignored": True})
    assert action.shape == (6,) and action.dtype == np.float32
    assert np.all(action == 1.0)
    chunk = spy.calls[-1][2][0]  # (h, 6)
    assert chunk.shape == (4, 6) and torch.all(chunk[0] > 1)


def test_history_is_zero_masked_in_normalised_space_and_rolls(policy):
    spy = _Spy(policy)
    rng = np.random.default_rng(1)
    obs = [_obs(rng) for _ in range(4)]
    for o in obs:
        policy.select_action(o)
    images0, wrench0, _ = spy.calls[0]  # (1, k, H, W), (1, k, 6)
    assert torch.all(images0[0, :2] == 0) and torch.all(wrench0[0, :2] == 0)  # missing steps are 0
    expected_w = (obs[0]["wrench"] - np.array(STATS.wrench_mean)) / np.array(STATS.wrench_std)
    np.testing.assert_allclose(wrench0[0, 2].numpy(), expected_w, rtol=1e-5)
    np.testing.assert_allclose(images0[0, 2].numpy(), (obs[0]["image"] - 100.0) / 50.0, rtol=1e-6)
    images3, wrench3, _ = spy.calls[3]  # after 4 steps the history holds obs 1, 2, 3 (oldest first)
    for i, o in enumerate(obs[1:]):
        np.testing.assert_allclose(images3[0, i].numpy(), (o["image"] - 100.0) / 50.0, rtol=1e-6)


def test_reset_clears_the_history(policy):
    rng = np.random.default_rng(2)
    first = policy.select_action(o := _obs(rng))
    policy.select_action(_obs(rng))
    policy.reset()
    assert np.array_equal(policy.select_action(o), first)


def test_predict_action_chunk_matches_select_action(policy):
    rng = np.random.default_rng(3)
    obs = [_obs(rng) for _ in range(3)]
    actions = [policy.select_action(o) for o in obs]
    history = {"image": np.stack([o["image"] for o in obs]), "wrench": np.stack([o["wrench"] for o in obs])}
    chunk = policy.predict_action_chunk(history)
    assert chunk.shape == (4, 6)
    np.testing.assert_allclose(np.clip(chunk[0], -1, 1), actions[-1], atol=1e-6)
    batched = policy.predict_action_chunk({k: np.stack([v, v]) for k, v in history.items()})
    assert batched.shape == (2, 4, 6)
    np.testing.assert_allclose(batched[1], chunk, atol=1e-6)


def test_wrong_observation_shape_is_refused(policy):
    with pytest.raises(ValueError, match="image_size=32"):
        policy.select_action({"image": np.zeros((64, 64), np.uint8), "wrench": np.zeros(6)})
    with pytest.raises(ValueError, match="wrench shape"):
        policy.select_action({"image": np.zeros((32, 32), np.uint8), "wrench": np.zeros(5)})


def test_transformer_head_is_deterministic_in_rollout_and_keeps_train_mode():
    torch.manual_seed(0)
    p = BCPolicy(get_preset("tiny", head=HeadConfig("transformer_encoder", dropout=0.5)), STATS).train()
    o = _obs(np.random.default_rng(4))
    a = p.select_action(o)
    p.reset()
    assert np.array_equal(p.select_action(o), a)
    assert p.network.training


def _batch(b=5, k=3, h=4, size=32, seed=0) -> dict[str, torch.Tensor]:
    g = torch.Generator().manual_seed(seed)
    return {
        OBS_IMAGES: torch.randn(b, k, size, size, generator=g),
        OBS_WRENCH: torch.randn(b, k, 6, generator=g),
        ACTION: torch.rand(b, h, 6, generator=g) * 2 - 1,
    }


def test_forward_is_mse_over_the_horizon_and_does_not_mutate(policy):
    batch = _batch()
    before = {k: v.clone() for k, v in batch.items()}
    loss, metrics = policy(batch)
    for key in batch:
        assert torch.equal(batch[key], before[key]), key
    pred = policy.network(batch[OBS_IMAGES], batch[OBS_WRENCH])
    torch.testing.assert_close(loss, ((pred - batch[ACTION]) ** 2).mean())
    assert metrics["mse"] == pytest.approx(loss.item())
    assert {"mse/fx", "mse/tz"} <= set(metrics)
    loss.backward()
    assert all(p.grad is not None for p in policy.network.parameters())


def test_action_mask_ignores_padded_targets(policy):
    batch = _batch()
    mask = torch.ones(5, 4, dtype=torch.bool)
    mask[:, 2:] = False  # the last two steps are padding at an episode end
    batch[ACTION_MASK] = mask
    loss, _ = policy(batch)
    shifted = dict(batch, **{ACTION: batch[ACTION].clone()})
    shifted[ACTION][:, 2:] = 123.0
    loss2, _ = policy(shifted)
    assert torch.equal(loss, loss2)
    pred = policy.network(batch[OBS_IMAGES], batch[OBS_WRENCH])
    torch.testing.assert_close(loss, ((pred - batch[ACTION])[:, :2] ** 2).mean())
    assert torch.equal(batch[ACTION_MASK], mask)


def test_observation_mask_zeroes_missing_steps(policy):
    batch = _batch()
    batch[OBS_MASK] = torch.tensor([[False, True, True]] * 5)
    zeroed = dict(batch)
    zeroed[OBS_IMAGES] = batch[OBS_IMAGES].clone()
    zeroed[OBS_IMAGES][:, 0] = 0
    zeroed[OBS_WRENCH] = batch[OBS_WRENCH].clone()
    zeroed[OBS_WRENCH][:, 0] = 0
    torch.testing.assert_close(policy(batch)[0], policy(zeroed)[0])
    assert batch[OBS_IMAGES][:, 0].abs().sum() > 0  # not mutated


def test_norm_stats():
    rng = np.random.default_rng(0)
    wrench = rng.normal(size=(100, 6)) * [1, 2, 3, 1e-3, 1e-3, 0]
    stats = NormStats.from_data(wrench, rng.integers(0, 256, (10, 8, 8), dtype=np.uint8))
    assert stats.wrench_std[1] == pytest.approx(wrench[:, 1].std()) and stats.wrench_std[5] > 0
    with pytest.raises(ValueError, match="> 0"):
        NormStats(wrench_std=(1, 1, 1, 1, 1, 0))
    with pytest.raises(ValueError, match="6 entries"):
        NormStats(wrench_mean=(0, 0))


def test_agrees_with_the_data_package():
    """Batch keys and normalisation statistics are shared with connector_bc.data (the sampler)."""
    from connector_bc.data import keys, normalization  # the project's own modules: never a skip
    assert (keys.OBS_IMAGES, keys.OBS_WRENCH, keys.OBS_MASK, keys.ACTION, keys.ACTION_MASK) == (
        OBS_IMAGES, OBS_WRENCH, OBS_MASK, ACTION, ACTION_MASK,
    )  # fmt: skip
    theirs = normalization.NormStats([0, 0, -2, 0, 0, 0], [1, 1, 3, 1e-3, 1e-3, 1e-3], 100.0, 50.0)
    policy = BCPolicy(get_preset("tiny"), theirs)
    w = np.array([0.5, -1, 2, 1e-3, 0, -2e-3], np.float32)
    img = np.arange(32 * 32, dtype=np.uint8).reshape(32, 32)
    np.testing.assert_allclose(policy.normalize_wrench(w).numpy(), theirs.normalize_wrench(w), rtol=1e-6)
    np.testing.assert_allclose(policy.normalize_images(img).numpy(), theirs.normalize_image(img), rtol=1e-6)


def test_forward_accepts_raw_uint8_images(policy):
    batch = _batch()
    raw = torch.randint(0, 256, batch[OBS_IMAGES].shape, dtype=torch.uint8)
    normalised = dict(batch, **{OBS_IMAGES: (raw.float() - STATS.image_mean) / STATS.image_std})
    torch.testing.assert_close(policy(dict(batch, **{OBS_IMAGES: raw}))[0], policy(normalised)[0])


def test_norm_stats_record_must_be_whole():
    record = NormStats().to_dict()
    assert NormStats.from_dict(record) == NormStats()
    with pytest.raises(ValueError, match=r"missing fields \['image_std'\]"):
        NormStats.from_dict({k: v for k, v in record.items() if k != "image_std"})
    with pytest.raises(ValueError, match=r"unknown fields \['extra'\]"):
        NormStats.from_dict(dict(record, extra=1))


@pytest.mark.parametrize("bad", [float("inf"), float("-inf"), float("nan")])
def test_non_finite_network_output_reaches_the_run_loop_as_invalid_action(policy, bad):
    """Issue 19 #3: select_action clipped ±inf to ±1, a full-scale push the run loop never saw."""
    from connector_bc.rollout import run_episode

    with torch.no_grad():
        policy.network.head.net[-1].bias.fill_(bad)
    action = policy.select_action(_obs(np.random.default_rng(0)))
    assert not np.all(np.isfinite(action))

    class _Robot:
        sent: list = []

        def reset(self, start_pose):
            return _obs(np.random.default_rng(1)), {}

        def step(self, action):
            self.sent.append(action)
            return _obs(np.random.default_rng(2)), {}, False

        def stop(self):
            pass

    robot = _Robot()
    result = run_episode(robot, policy, None, max_steps=5)
    assert result.stop_reason == "invalid_action" and robot.sent == []
