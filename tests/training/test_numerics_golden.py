"""The golden numerics test (issue 39, connector_bc/numerics.py): a tiny policy trained on a
synthetic store must give the committed weights checksum of today's NUMERICS_VERSION. A change
that moves the checksum fails here until the version is bumped and the new checksum recorded."""

from __future__ import annotations

import numpy as np
import pytest
import torch
from safetensors.torch import load_file

from connector_bc import numerics
from connector_bc.data.synthetic import write_synthetic_store
from connector_bc.training.config import TrainConfig
from connector_bc.training.trainer import train_run


def golden_run(tmp_path) -> dict[str, torch.Tensor]:
    """Two epochs of the tiny preset on a 4 + 2 episode synthetic store, seed 0, one thread."""
    store = write_synthetic_store(tmp_path / "golden.zarr", n_train=4, n_val=2, image_size=32, steps=(20, 30))
    cfg = TrainConfig(data=store.path, out=tmp_path / "run", preset="tiny", epochs=2, trials=0, progress=False,
                      threads=1)
    train_run(cfg, 0, tmp_path / "run")
    return load_file(tmp_path / "run" / "last" / "model.safetensors")


def check_golden(weights: dict[str, torch.Tensor], version: int = numerics.NUMERICS_VERSION) -> str:
    """'' when the weights match the golden of ``version``, else the reason (the failure's message)."""
    golden = numerics.GOLDEN.get(version)
    sha = numerics.weights_checksum(weights)
    if golden is None or not golden["sha256"]:
        return f"NUMERICS_VERSION {version} has no golden checksum: record sha256 {sha} in numerics.GOLDEN"
    same_machine = (golden["capability"] == torch.backends.cpu.get_cpu_capability()
                    and golden["torch"] == torch.__version__)
    if same_machine and sha != golden["sha256"]:
        return (f"the training numerics changed: weights sha256 {sha[:16]}, golden {golden['sha256'][:16]} for "
                f"numerics {version}: bump NUMERICS_VERSION in connector_bc/numerics.py and record the new checksum")
    if not same_machine:  # another CPU's kernels round differently: the fingerprint, to 1e-3
        got = np.array(numerics.weights_fingerprint(weights))
        if got.shape != np.shape(golden["fingerprint"]) or not np.allclose(got, golden["fingerprint"], rtol=1e-3,
                                                                            atol=1e-5):
            return f"the training numerics changed: weights fingerprint off golden numerics {version}"
    return ""


def test_the_tiny_golden_run_gives_the_committed_checksum(tmp_path):
    assert check_golden(golden_run(tmp_path)) == ""


def test_a_deliberate_numerics_change_fails_until_the_version_is_bumped(tmp_path, monkeypatch):
    """The weights of another optimizer arithmetic (Adam's eps 1e-8 -> 1e-6 through torch.optim)
    fail the golden check; a bumped version with its own recorded checksum passes."""
    real_adam = torch.optim.Adam

    def other_adam(params, **kw):
        return real_adam(params, **{**kw, "eps": 1e-6})

    monkeypatch.setattr(torch.optim, "Adam", other_adam)
    weights = golden_run(tmp_path)
    assert "numerics changed" in check_golden(weights)
    bumped = numerics.NUMERICS_VERSION + 1
    monkeypatch.setitem(numerics.GOLDEN, bumped, {"sha256": numerics.weights_checksum(weights),
                                                  "capability": torch.backends.cpu.get_cpu_capability(),
                                                  "torch": torch.__version__,
                                                  "fingerprint": numerics.weights_fingerprint(weights)})
    assert check_golden(weights, bumped) == ""


def test_records_say_their_version_and_old_ones_are_dated():
    assert numerics.numerics_of({"numerics": 3}) == 3
    assert numerics.numerics_of({"finished": "2026-12-18T10:00:00+0000"}) == 1
    assert numerics.numerics_of({"finished": "2026-12-17T08:49:00+0100"}) == 0  # 07:49 UTC, a minute before
    assert numerics.numerics_of({}) == 0
