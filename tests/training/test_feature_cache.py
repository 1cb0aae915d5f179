"""The frozen backbone's feature cache (training/feature_cache.py, issue 38): computed once per
store, served only under the key it was computed with, and what a frozen run trains on."""

from __future__ import annotations

import json

import numpy as np
import pytest
import torch

from connector_bc.data.augment import AugmentConfig
from connector_bc.data.dataset import DemoDataset, SamplerConfig
from connector_bc.data.synthetic import write_synthetic_store
from connector_bc.policy.vision import VisionConfig, build_vision_backbone
from connector_bc.training.feature_cache import (FeatureCacheMismatchError, cache_dir, cache_key, frame_features,
                                                 load_features)

torch.set_num_threads(1)


@pytest.fixture(scope="module")
def frozen():
    return build_vision_backbone(VisionConfig(name="efficientnet_lite0", pretrained="IMAGENET", frozen=True), 2, 32)


def _store(path, seed=0):
    return write_synthetic_store(path, n_train=2, n_val=1, image_size=32, steps=(5, 6), seed=seed)


def test_the_cache_is_computed_once_and_is_what_a_frozen_sample_reads(tmp_path, frozen):
    store = _store(tmp_path / "s.zarr")
    data = DemoDataset(store, "train", SamplerConfig(history=2, horizon=2, augment=AugmentConfig(enabled=False)))
    features = frame_features(store, frozen, "efficientnet_lite0", 32, data.stats, progress=False)
    assert features.shape == (store.n_steps + 1, 1280)
    files = sorted(p.name for p in cache_dir(store).iterdir() if p.suffix != ".lock")
    assert len(files) == 2 and files[0].endswith(".json") and files[1].endswith(".npy")
    mtime = (cache_dir(store) / files[1]).stat().st_mtime_ns
    frame_features(store, frozen, "efficientnet_lite0", 32, data.stats, progress=False)
    assert (cache_dir(store) / files[1]).stat().st_mtime_ns == mtime  # served, not recomputed
    images = data[0]["observation.images"]  # sample 0 is an episode's first step: history step 0 is missing
    data.use_frame_features(features)
    cached = data[0]["observation.images"]
    with torch.no_grad():
        torch.testing.assert_close(cached, frozen.frame_features(images), rtol=1e-4, atol=1e-4)


def test_the_cache_is_refused_for_another_backbone_store_or_normalisation(tmp_path, frozen):
    store, other = _store(tmp_path / "a.zarr"), _store(tmp_path / "b.zarr", seed=1)
    stats = DemoDataset(store, "train", SamplerConfig(history=2, horizon=2)).stats
    frame_features(store, frozen, "efficientnet_lite0", 32, stats, progress=False)
    path = next(cache_dir(store).glob("*.npy"))
    weights = frozen.weights_digest()
    torch.manual_seed(5)
    random_init = build_vision_backbone(VisionConfig(name="efficientnet_lite0", frozen=True), 2, 32)
    torch.manual_seed(6)  # one random draw for every training seed: one cache per store
    assert build_vision_backbone(VisionConfig(name="efficientnet_lite0", frozen=True), 2, 32).weights_digest() == \
        random_init.weights_digest()
    for key, field in ((cache_key(other, "efficientnet_lite0", weights, 32, stats), "store"),
                       (cache_key(store, "resnet18", weights, 32, stats), "backbone"),
                       (cache_key(store, "efficientnet_lite0", random_init.weights_digest(), 32, stats),
                        "weights_sha256"),
                       (cache_key(store, "efficientnet_lite0", weights, 64, stats), "image_size")):
        with pytest.raises(FeatureCacheMismatchError, match=f"field {field} is") as err:
            load_features(path, key)
        assert "\n" not in str(err.value)
    moved = json.loads(path.with_suffix(".json").read_text())
    moved["store_digest"] = "0" * 64  # the same path, other frames (a store collected again)
    path.with_suffix(".json").write_text(json.dumps(moved))
    with pytest.raises(FeatureCacheMismatchError, match="field store_digest is"):
        load_features(path, cache_key(store, "efficientnet_lite0", weights, 32, stats))


def test_a_dataset_refuses_features_of_another_length(tmp_path):
    store = _store(tmp_path / "s.zarr")
    data = DemoDataset(store, "train", SamplerConfig(history=2, horizon=2))
    with pytest.raises(ValueError, match="cached frame features, expected"):
        data.use_frame_features(np.zeros((store.n_steps, 4), np.float32))


@pytest.mark.slow
def test_a_tiny_frozen_train_at_64_px_caches_beside_the_store(tmp_path):
    from connector_bc.cli import main

    store = write_synthetic_store(tmp_path / "s.zarr", n_train=2, n_val=1, image_size=64, steps=(8, 10))
    run = tmp_path / "run"
    assert main(["train", "--data", str(store.path), "--out", str(run), "--preset", "tiny", "--vision",
                 "efficientnet_lite0", "--pretrained", "IMAGENET", "--frozen", "--image-size", "64", "--trials", "0",
                 "--no-progress", "--threads", "1"]) == 0
    vision = json.loads((run / "best" / "config.json").read_text())["config"]["vision"]
    assert vision["frozen"] is True and len(list(cache_dir(store).glob("*.npy"))) == 1
    assert json.loads((run / "train_config.json").read_text())["train"]["augment"] == "False"


def test_two_workers_on_one_store_compute_its_features_once(tmp_path, frozen, monkeypatch):
    import threading

    import connector_bc.training.feature_cache as feature_cache

    store = _store(tmp_path / "s.zarr")
    data = DemoDataset(store, "train", SamplerConfig(history=2, horizon=2, augment=AugmentConfig(enabled=False)))
    passes = []
    real = feature_cache.compute_features
    monkeypatch.setattr(feature_cache, "compute_features", lambda *a, **k: passes.append(1) or real(*a, **k))
    results = []
    workers = [threading.Thread(target=lambda: results.append(
        frame_features(store, frozen, "efficientnet_lite0", 32, data.stats, progress=False))) for _ in range(2)]
    for worker in workers:
        worker.start()
    for worker in workers:
        worker.join()
    assert len(passes) == 1 and len(results) == 2
    np.testing.assert_array_equal(results[0], results[1])
