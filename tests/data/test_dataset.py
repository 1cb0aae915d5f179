import numpy as np
import pytest
import torch

from connector_bc.data import keys
from connector_bc.data.augment import AugmentConfig
from connector_bc.data.dataset import DemoDataset, SamplerConfig
from connector_bc.data.normalization import compute_stats
from connector_bc.data.synthetic import write_synthetic_store

torch.set_num_threads(1)


@pytest.fixture(scope="module")
def store(tmp_path_factory):
    return write_synthetic_store(tmp_path_factory.mktemp("d") / "s.zarr", n_train=4, n_val=2, image_size=16, steps=(12, 20))


def _first_sample_of(ds: DemoDataset, episode: int, t: int) -> int:
    for i in range(len(ds)):
        if ds.sample_location(i) == (episode, t):
            return i
    raise AssertionError("no such sample")


def test_batch_shapes_through_a_dataloader(store):
    ds = DemoDataset(store, "train", SamplerConfig(history=5, horizon=3))
    batch = next(iter(torch.utils.data.DataLoader(ds, batch_size=8, shuffle=True)))
    assert batch[keys.OBS_IMAGES].shape == (8, 5, 16, 16) and batch[keys.OBS_IMAGES].dtype == torch.float32
    assert batch[keys.OBS_WRENCH].shape == (8, 5, 6)
    assert batch[keys.ACTION].shape == (8, 3, 6)
    assert batch[keys.OBS_MASK].shape == (8, 5) and batch[keys.OBS_MASK].dtype == torch.bool
    assert batch[keys.ACTION_MASK].shape == (8, 3)
    assert ds.in_memory
    assert len(ds) == sum(store.episode_lengths[i] for i in store.split_indices("train"))


def test_history_masking_at_episode_start(store):
    cfg = SamplerConfig(history=4, horizon=2, augment=AugmentConfig(enabled=False))
    ds = DemoDataset(store, "train", cfg)
    ep = store.episode(0)
    s = ds[_first_sample_of(ds, 0, 1)]  # t = 1: history -2, -1, 0, 1
    assert s[keys.OBS_MASK].tolist() == [False, False, True, True]
    assert torch.all(s[keys.OBS_IMAGES][:2] == 0) and torch.all(s[keys.OBS_WRENCH][:2] == 0)
    want_w = (ep["wrench"][:2] - ds.stats.wrench_mean) / ds.stats.wrench_std
    np.testing.assert_allclose(s[keys.OBS_WRENCH][2:].numpy(), want_w, rtol=1e-5, atol=1e-5)
    want_i = (ep["image"][1].astype(np.float32) - ds.stats.image_mean) / ds.stats.image_std
    np.testing.assert_allclose(s[keys.OBS_IMAGES][3].numpy(), want_i, rtol=1e-5, atol=1e-5)
    np.testing.assert_array_equal(s[keys.ACTION].numpy(), ep["action"][1:3])


def test_horizon_padding_at_episode_end(store):
    ep = store.episode(0)
    T = len(ep["action"])
    pad = DemoDataset(store, "train", SamplerConfig(history=2, horizon=4))
    s = pad[_first_sample_of(pad, 0, T - 2)]
    assert s[keys.ACTION_MASK].tolist() == [True, True, False, False]
    np.testing.assert_array_equal(s[keys.ACTION].numpy(), ep["action"][[T - 2, T - 1, T - 1, T - 1]])

    drop = DemoDataset(store, "train", SamplerConfig(history=2, horizon=4, episode_end="drop"))
    lengths = store.episode_lengths[store.split_indices("train")]
    assert len(drop) == int(np.sum(lengths - 4 + 1))
    assert all(drop[i][keys.ACTION_MASK].all() for i in range(0, len(drop), 7))


def test_stats_come_from_the_training_split_only(store):
    train_ids = store.split_indices("train")
    want = compute_stats([store.episode(int(e))["wrench"] for e in train_ids], [store.episode(int(e))["image"] for e in train_ids])
    val = DemoDataset(store, "val", SamplerConfig())
    np.testing.assert_allclose(val.stats.wrench_mean, want.wrench_mean, rtol=1e-5)
    np.testing.assert_allclose(val.stats.wrench_std, want.wrench_std, rtol=1e-5)
    assert val.stats.image_mean == pytest.approx(want.image_mean)
    everything = compute_stats([store.episode(e)["wrench"] for e in range(store.n_episodes)], [np.zeros((1, 1))])
    assert not np.allclose(everything.wrench_mean, want.wrench_mean)
    assert val.stats.to_dict() == type(val.stats).from_dict(val.stats.to_dict()).to_dict()


def test_subset_uses_the_first_m_training_episodes(store):
    ds = DemoDataset(store, "train", SamplerConfig(max_episodes=2))
    assert ds.episodes.tolist() == store.split_indices("train")[:2].tolist()
    assert {ds.sample_location(i)[0] for i in range(len(ds))} == set(ds.episodes.tolist())


def test_augmentation_is_one_map_for_the_history_seeded_and_train_only(store):
    cfg = SamplerConfig(history=3, horizon=1, augment=AugmentConfig(brightness=0.2, contrast=0.2))
    plain_cfg = SamplerConfig(history=3, horizon=1, augment=AugmentConfig(enabled=False))
    aug, plain = DemoDataset(store, "train", cfg), DemoDataset(store, "train", plain_cfg)
    i = _first_sample_of(aug, 0, 8)
    a, p = aug[i][keys.OBS_IMAGES].numpy(), plain[i][keys.OBS_IMAGES].numpy()
    assert not np.allclose(a, p)
    # One affine map I' = alpha * I + beta for all frames (no clipping on this synthetic data):
    raw = (p * plain.stats.image_std + plain.stats.image_mean).ravel()
    out = (a * aug.stats.image_std + aug.stats.image_mean).ravel()
    alpha, beta = np.polyfit(raw, out, 1)
    np.testing.assert_allclose(alpha * raw + beta, out, atol=1e-2)
    assert 1.0 <= alpha <= 1.2 + 1e-6
    np.testing.assert_array_equal(aug[i][keys.OBS_IMAGES].numpy(), a)  # seeded
    aug.set_epoch(1)
    assert not np.allclose(aug[i][keys.OBS_IMAGES].numpy(), a)
    val = DemoDataset(store, "val", cfg, stats=aug.stats)
    assert not val.augmenting
    np.testing.assert_array_equal(val[0][keys.OBS_IMAGES].numpy(), DemoDataset(store, "val", plain_cfg)[0][keys.OBS_IMAGES].numpy())


def test_lazy_zarr_reads_match_ram(store):
    cfg = SamplerConfig(history=4, horizon=3)
    ram, lazy = DemoDataset(store, "train", cfg), DemoDataset(store, "train", SamplerConfig(history=4, horizon=3, in_memory=False))
    assert not lazy.in_memory
    for i in (0, 5, len(ram) - 1):
        for key in (keys.OBS_IMAGES, keys.OBS_WRENCH, keys.ACTION):
            torch.testing.assert_close(ram[i][key], lazy[i][key])


def test_config_validation():
    with pytest.raises(ValueError, match="history"):
        SamplerConfig(history=0)
    with pytest.raises(ValueError, match="episode_end"):
        SamplerConfig(episode_end="wrap")
