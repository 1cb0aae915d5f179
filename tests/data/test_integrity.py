"""The store knows its own integrity (issue 19 #1): a deleted, truncated or bit-flipped chunk of
any array is found by `dataset validate` (fast or --deep) and refused by `train`, always as one
line that names the array."""

from __future__ import annotations

import numpy as np
import pytest

from connector_bc.data import schema
from connector_bc.data.store import DemoStore, StoreError
from connector_bc.data.synthetic import write_synthetic_store
from connector_bc.data.validate import validate_store
from connector_bc.training.trainer import check_store


@pytest.fixture
def store_path(tmp_path):
    write_synthetic_store(tmp_path / "s.zarr", n_train=3, n_val=1, image_size=8)
    return tmp_path / "s.zarr"


def _chunk(path, key):
    chunks = sorted(p for p in (path / "data" / key / "c").rglob("*") if p.is_file())
    assert chunks, key
    return chunks[0]


@pytest.mark.parametrize("key", list(schema.STEP_KEYS))
def test_a_deleted_chunk_is_found_fast_and_train_refuses(store_path, key):
    assert validate_store(store_path).ok
    _chunk(store_path, key).unlink()
    problems = validate_store(store_path).problems
    assert any(p.startswith(f"data/{key}: ") and "missing on disk" in p for p in problems), problems
    with pytest.raises(StoreError, match=f"data/{key}"):
        check_store(store_path)


@pytest.mark.parametrize("key", list(schema.STEP_KEYS))
def test_a_truncated_chunk_is_found_and_names_its_array(store_path, key):
    chunk = _chunk(store_path, key)
    chunk.write_bytes(chunk.read_bytes()[: max(1, chunk.stat().st_size // 2)])
    deep = validate_store(store_path, deep=True).problems
    assert any(p.startswith(f"data/{key}: ") and "unreadable" in p for p in deep), deep
    assert all("\n" not in p for p in deep)
    if key in ("wrench", "action", "time"):  # the arrays the fast check reads
        with pytest.raises(StoreError, match=f"data/{key}"):
            check_store(store_path)


@pytest.mark.parametrize("key", list(schema.STEP_KEYS))
def test_a_flipped_bit_is_found_by_the_deep_check(store_path, key):
    chunk = _chunk(store_path, key)
    data = bytearray(chunk.read_bytes())
    data[len(data) // 2] ^= 0x10
    chunk.write_bytes(bytes(data))
    deep = validate_store(store_path, deep=True).problems
    assert any(("checksum mismatch" in p) or (p.startswith(f"data/{key}: ") and "unreadable" in p)
               for p in deep), deep


def test_checksums_are_written_with_each_episode_and_a_v1_store_is_upgraded(store_path):
    store = DemoStore.open(store_path)
    sums = store.episodes_table()["checksum"]
    assert store.format_version == 3 and len(sums) == store.n_episodes and all(len(s) == 64 for s in sums)
    import zarr

    root = zarr.open_group(store_path, mode="r+")
    for name in ("meta/episodes/checksum", "meta/episodes/actor_checksum", "data/actor"):  # as v1 wrote it
        del root[name]
    root.attrs["format_version"] = 1
    assert validate_store(store_path).ok  # a v1 store stays readable
    upgraded = DemoStore.open(store_path, mode="a")
    assert upgraded.format_version == 3  # v1 -> v2 (checksums) -> v3 (actor column)
    np.testing.assert_array_equal(upgraded.episodes_table()["checksum"], sums)
    assert validate_store(store_path, deep=True).ok


def test_format_version_zero_is_refused(store_path):
    import zarr

    zarr.open_group(store_path, mode="r+").attrs["format_version"] = 0
    with pytest.raises(StoreError, match="format_version = 0"):
        DemoStore.open(store_path)
    assert any("format_version: 0" in p for p in validate_store(store_path).problems)


def test_a_v1_store_with_unwritten_all_zero_chunks_is_accepted_and_upgraded(store_path):
    """Before format 2 zarr did not write all-zero chunks (the `attempt` column of a store with no
    retries): such a store must still validate and train, and the upgrade writes the chunks."""
    import zarr

    chunk = store_path / "meta" / "episodes" / "attempt" / "c" / "0"
    chunk.unlink()
    root = zarr.open_group(store_path, mode="r+")
    del root["meta/episodes/checksum"]
    root.attrs["format_version"] = 1
    report = validate_store(store_path)
    assert report.ok and any("absent on disk" in n for n in report.notes), report
    check_store(store_path)  # train accepts it
    DemoStore.open(store_path, mode="a")  # upgrade: writes the absent chunk, adds checksums
    assert chunk.is_file()
    assert validate_store(store_path, deep=True).ok
