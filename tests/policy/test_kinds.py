"""Policy kinds (bc, act, diffusion): each overfits a tiny batch, and save -> load is exact."""

from __future__ import annotations

import dataclasses
import json
import pickle

import numpy as np
import pytest
import torch

from connector_bc.policy.checkpoint import CheckpointError
from connector_bc.policy.model import POLICY_KINDS, count_parameters
from connector_bc.policy.presets import get_preset
from connector_bc.policy.runtime import ACTION, ACTION_MASK, OBS_IMAGES, OBS_WRENCH, BCPolicy, NormStats

STATS = NormStats(wrench_mean=(0.1, 0, -2, 0, 0, 1e-4), wrench_std=(1, 1, 3, 1e-3, 2e-3, 1e-3), image_mean=90.5,
                  image_std=40.25)


def _batch(config, n: int = 4, seed: int = 0) -> dict[str, torch.Tensor]:
    gen = torch.Generator().manual_seed(seed)
    s, k, h = config.image_size, config.history, config.horizon
    mask = torch.ones(n, h, dtype=torch.bool)
    mask[0, -1] = False  # a padded target past an episode's end
    return {OBS_IMAGES: torch.randn(n, k, s, s, generator=gen), OBS_WRENCH: torch.randn(n, k, 6, generator=gen),
            ACTION: torch.rand(n, h, 6, generator=gen) * 1.6 - 0.8, ACTION_MASK: mask}


def _fixed_seed_loss(policy, batch, seed: int = 123) -> float:
    """The training loss with its noise fixed (diffusion draws t and the noise; ACT draws z)."""
    state = torch.get_rng_state()
    torch.manual_seed(seed)
    with torch.no_grad():
        loss = float(policy(batch)[0])
    torch.set_rng_state(state)
    return loss


@pytest.mark.parametrize("kind", POLICY_KINDS)
def test_each_kind_overfits_a_tiny_batch(kind):
    """bc and ACT: the executed chunk's MSE falls below a fifth in 150 Adam steps. Diffusion: the
    denoising loss at fixed noise falls below 0.8 of its start in 200 steps (epsilon prediction at
    every noise level is slow to drive to zero; a U-Net of 32-64 channels, tiny otherwise)."""
    torch.manual_seed(0)
    config = get_preset("tiny", kind=kind)
    if kind == "act":  # no dropout: a fixed batch must be fitted, not regularised
        config = dataclasses.replace(config, act=dataclasses.replace(config.act, dropout=0.0))
    if kind == "diffusion":
        config = dataclasses.replace(config, diffusion=dataclasses.replace(
            config.diffusion, down_dims=(32, 64), n_groups=8, step_embed_dim=16))
    policy = BCPolicy(config, STATS)
    batch = _batch(config, n=2)
    optimizer = torch.optim.Adam(policy.network.parameters(), lr=3e-3)

    def measure() -> float:
        policy.eval()
        with torch.no_grad():
            value = _fixed_seed_loss(policy, batch) if kind == "diffusion" else float(policy.validation_loss(batch)[0])
        policy.train()
        return value

    before = measure()
    for _ in range(200 if kind == "diffusion" else 150):
        loss, _ = policy(batch)
        optimizer.zero_grad()
        loss.backward()
        optimizer.step()
    after = measure()
    assert after < (0.8 if kind == "diffusion" else 0.2) * before, (kind, before, after)


@pytest.mark.parametrize("kind", POLICY_KINDS)
def test_save_load_round_trip_is_exact(tmp_path, kind, monkeypatch):
    torch.manual_seed(0)
    policy = BCPolicy(get_preset("tiny", kind=kind), STATS)
    path = policy.save(tmp_path / "ckpt")
    monkeypatch.setattr(torch, "load", lambda *a, **k: pytest.fail("torch.load used"))
    monkeypatch.setattr(pickle, "loads", lambda *a, **k: pytest.fail("unpickling used"))
    loaded = BCPolicy.load(path)
    assert loaded.config == policy.config and loaded.stats == STATS
    assert type(loaded.network) is type(policy.network)
    a, b = policy.network.state_dict(), loaded.network.state_dict()
    assert a.keys() == b.keys() and all(torch.equal(a[k], b[k]) for k in a)
    rng = np.random.default_rng(0)
    size = policy.config.image_size
    observations = [{"image": rng.integers(0, 256, (size, size), dtype=np.uint8),
                     "wrench": rng.normal(size=6).astype(np.float32) * 1e-3} for _ in range(4)]
    for p in (policy, loaded):
        p.reset()
    for obs in observations:  # diffusion: the same noise seed after reset, so the same samples
        assert np.array_equal(policy.select_action(obs), loaded.select_action(obs))


def test_config_json_keeps_bc_unchanged_and_names_the_other_kinds(tmp_path):
    docs = {}
    for kind in POLICY_KINDS:
        docs[kind] = json.loads((BCPolicy(get_preset("tiny", kind=kind)).save(tmp_path / kind) / "config.json")
                                .read_text())["config"]
    assert {"kind", "act", "diffusion"}.isdisjoint(docs["bc"]) and "head" in docs["bc"]
    assert docs["act"]["kind"] == "act" and "act" in docs["act"] and {"diffusion", "head"}.isdisjoint(docs["act"])
    assert docs["diffusion"]["kind"] == "diffusion" and "act" not in docs["diffusion"]
    doc = json.loads((tmp_path / "act" / "config.json").read_text())
    doc["config"]["act"]["image_encoder"] = "hologram"
    (tmp_path / "act" / "config.json").write_text(json.dumps(doc))
    with pytest.raises(CheckpointError, match="image_encoder"):
        BCPolicy.load(tmp_path / "act")


def test_act_per_frame_encoder_has_spatial_tokens():
    config = get_preset("tiny", kind="act")
    config = dataclasses.replace(config, act=dataclasses.replace(config.act, image_encoder="per_frame"))
    net = BCPolicy(config).network
    assert net.image_tokens == config.history * 8 * 8  # 32 px -> two stride-2 convs -> 8 x 8 cells per frame
    images, wrench = net.example_inputs(2)
    assert net(images, wrench).shape == (2, config.horizon, 6)
    with pytest.raises(ValueError, match="per_frame"):
        BCPolicy(dataclasses.replace(config, vision=dataclasses.replace(config.vision, name="resnet18")))


def test_act_and_diffusion_sizes_are_the_documented_ones():
    # the numbers written in policy/act.py and policy/diffusion.py
    assert count_parameters(BCPolicy(get_preset("cpu", kind="act")).network) == 1_228_135
    assert count_parameters(BCPolicy(get_preset("cpu", kind="diffusion")).network) == 1_456_935
    assert get_preset("cpu", kind="act").horizon == 20 and get_preset("cpu", kind="diffusion").horizon == 16
    assert get_preset("cpu").to_dict() == get_preset("cpu", kind="bc").to_dict()


def test_diffusion_inference_steps_and_sampling_are_deterministic_per_episode():
    torch.manual_seed(0)
    policy = BCPolicy(get_preset("tiny", kind="diffusion"))
    images, wrench = policy.network.example_inputs(1)
    with torch.no_grad():
        policy.reset()
        a = policy.network(images, wrench)
        policy.reset()
        b = policy.network(images, wrench)
        c = policy.network(images, wrench)  # the generator moved on: other noise
    assert torch.equal(a, b) and not torch.equal(b, c)
    assert float(a.abs().max()) <= 1.0  # clip_sample
    policy.network.set_inference_steps(2)
    assert policy.config.diffusion.inference_steps == 2


def test_act_works_in_standardised_actions_with_the_training_splits_statistics(tmp_path):
    """ACT's beta assumes unit-variance actions: it fits its targets standardised and returns the
    chunk in the action units; the statistics travel with the weights."""
    config = get_preset("tiny", kind="act")
    policy = BCPolicy(config, STATS)
    net = policy.network
    actions = torch.randn(500, 6) * torch.tensor([0.1, 0.2, 0.15, 0.0, 0.0, 0.05]) + 0.3
    net.fit_action_stats(actions)
    net.eval()  # no dropout: the two passes must agree
    assert torch.allclose(net.action_mean, actions.mean(0))
    assert torch.allclose(net.action_std[[0, 1, 2, 5]], actions.std(0)[[0, 1, 2, 5]])
    assert torch.equal(net.action_std[[3, 4]], torch.ones(2))  # an axis that never moves keeps std 1
    batch = _batch(config)
    images, wrench = policy._inputs(batch)
    with torch.no_grad():
        w, img = net._observation(images, wrench)
        raw = net._decode(torch.zeros(len(images), config.act.latent_dim), w, img)
        assert torch.allclose(net(images, wrench), raw * net.action_std + net.action_mean)
    policy.save(tmp_path / "ckpt")
    loaded = BCPolicy.load(tmp_path / "ckpt")
    assert torch.equal(loaded.network.action_std, net.action_std) and torch.equal(loaded.network.action_mean, net.action_mean)


def test_training_fits_acts_action_statistics_on_the_training_split(tmp_path):
    from connector_bc.data.dataset import DemoDataset
    from connector_bc.data.synthetic import write_synthetic_store
    from connector_bc.training.config import TrainConfig
    from connector_bc.training.trainer import train_run

    store = tmp_path / "demos.zarr"
    write_synthetic_store(store, image_size=get_preset("tiny", kind="act").image_size)
    train_run(TrainConfig(data=store, out=tmp_path / "run", preset="tiny", policy="act", epochs=1, progress=False),
              0, tmp_path / "run")
    loaded = BCPolicy.load(tmp_path / "run" / "best")
    actions = torch.from_numpy(DemoDataset(store, "train").actions())
    assert torch.allclose(loaded.network.action_mean, actions.mean(0), atol=1e-6)


def test_acts_kl_trains_the_cvae_encoder_and_never_the_shared_backbones():
    """Undetached, the KL pressure flattened the observation tokens until ACT predicted the mean
    chunk: the backbones' gradients must not depend on beta."""
    config = get_preset("tiny", kind="act")
    batch = _batch(config)
    grads = []
    for beta in (0.0, 1000.0):
        cfg = dataclasses.replace(config, act=dataclasses.replace(config.act, kl_weight=beta, dropout=0.0))
        torch.manual_seed(0)
        policy = BCPolicy(cfg, STATS)
        torch.manual_seed(1)  # the same z draw for both
        policy(batch)[0].backward()
        grads.append({n: p.grad.clone() for n, p in policy.network.named_parameters()
                      if n.startswith(("vision", "sensor")) and p.grad is not None})
    assert grads[0] and grads[0].keys() == grads[1].keys()
    assert all(torch.allclose(grads[0][n], grads[1][n], atol=1e-6) for n in grads[0])


def test_diffusion_denoises_min_max_normalised_actions_and_returns_action_units(tmp_path):
    config = get_preset("tiny", kind="diffusion")
    policy = BCPolicy(config, STATS)
    net = policy.network
    actions = torch.rand(400, 6) * torch.tensor([0.9, 0.6, 0.8, 0.0, 0.0, 0.4]) - 0.3
    net.fit_action_stats(actions)
    low, high = actions.min(0).values, actions.max(0).values
    for axis in (0, 1, 2, 5):
        assert torch.allclose(net._normalise(low)[axis], torch.tensor(-1.0)) and torch.allclose(net._normalise(high)[axis], torch.tensor(1.0))
    assert torch.equal(net.action_half_range[[3, 4]], torch.ones(2))  # an axis that never moves stays
    net.eval()
    images, wrench = policy._inputs(_batch(config))
    with torch.no_grad():
        chunk = net(images, wrench)
    inside = (chunk >= net.action_center - net.action_half_range - 1e-5) & (chunk <= net.action_center + net.action_half_range + 1e-5)
    assert inside.all()  # DDIM clips to [-1, 1] in the normalised space: the training range in action units
    policy.save(tmp_path / "ckpt")
    loaded = BCPolicy.load(tmp_path / "ckpt").network
    assert torch.equal(loaded.action_center, net.action_center) and torch.equal(loaded.action_half_range, net.action_half_range)
