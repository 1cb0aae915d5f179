"""The torch ROCKET transform against a NumPy reference of the transform."""

from __future__ import annotations

import numpy as np
import pytest
import torch

from connector_bc.policy.sensor import RocketSensor, RocketTransform, SensorConfig, generate_rocket_kernels


def rocket_reference(x: np.ndarray, weights, lengths, biases, dilations, paddings) -> np.ndarray:
    """Plain-loop ROCKET: x (B, k, C) -> (B, 2K) = [ppv_0, max_0, ppv_1, max_1, ...]."""
    batch, k, _ = x.shape
    out = np.zeros((batch, 2 * len(lengths)))
    for b in range(batch):
        series = x[b].T.astype(np.float64)  # (C, k)
        for i, length in enumerate(lengths):
            d, p = int(dilations[i]), int(paddings[i])
            padded = np.pad(series, ((0, 0), (p, p)))
            n_out = k + 2 * p - (length - 1) * d
            conv = np.array([
                biases[i] + sum(weights[i, :, j] @ padded[:, t + j * d] for j in range(length)) for t in range(n_out)
            ])  # fmt: skip
            out[b, 2 * i] = np.mean(conv > 0)
            out[b, 2 * i + 1] = conv.max()
    return out


@pytest.mark.parametrize("history", [1, 2, 10])
def test_torch_transform_matches_numpy_reference(history):
    kernels = generate_rocket_kernels(64, 6, history, (1, 3, 5), 2, seed=3)
    x = np.random.default_rng(0).normal(size=(4, history, 6)).astype(np.float32)
    got = RocketTransform(kernels)(torch.from_numpy(x)).numpy()
    ref = rocket_reference(x, kernels.weights, kernels.lengths, kernels.biases, kernels.dilations, kernels.paddings)
    assert got.shape == (4, 128)
    np.testing.assert_allclose(got, ref, atol=1e-5)


def test_kernel_distribution_follows_the_paper():
    kernels = generate_rocket_kernels(512, 6, 10, (1, 3, 5), 2, seed=0)
    assert set(kernels.lengths.tolist()) == {1, 3, 5}
    assert set(kernels.dilations.tolist()) == {1, 2}
    assert set(kernels.paddings.tolist()) > {0}
    assert np.all((kernels.biases >= -1) & (kernels.biases <= 1))
    used = np.abs(kernels.weights).sum(axis=2) > 0  # (K, C): channels each kernel reads
    assert used.sum(1).min() >= 1 and used.sum(1).max() > 1  # random channel subsets
    beyond = np.arange(5)[None, None, :] >= kernels.lengths[:, None, None]
    assert np.all(kernels.weights[np.broadcast_to(beyond, kernels.weights.shape)] == 0)


def test_kernels_fixed_by_seed():
    a = RocketSensor(10, 6, SensorConfig("rocket", rocket_seed=1))
    b = RocketSensor(10, 6, SensorConfig("rocket", rocket_seed=1))
    c = RocketSensor(10, 6, SensorConfig("rocket", rocket_seed=2))
    assert torch.equal(a.transform.weights, b.transform.weights)
    assert not torch.equal(a.transform.weights, c.transform.weights)
    assert a.transform(torch.randn(2, 10, 6)).shape == (2, 1024)


def test_loaded_kernels_replace_the_seeded_ones():
    a = RocketSensor(10, 6, SensorConfig("rocket", rocket_seed=1))
    b = RocketSensor(10, 6, SensorConfig("rocket", rocket_seed=2))
    b.load_state_dict(a.state_dict())
    x = torch.randn(3, 10, 6)
    assert torch.equal(a(x), b(x))


def test_only_the_projection_is_trained():
    sensor = RocketSensor(10, 6, SensorConfig("rocket"))
    x = torch.randn(2, 10, 6)
    sensor(x).sum().backward()
    assert sensor.proj.weight.grad is not None
    assert all(not b.requires_grad for b in sensor.transform.buffers())
