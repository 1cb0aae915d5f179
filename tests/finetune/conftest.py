"""A tiny BC run in about a second, for the residual RL tests.

The other end-to-end tests build a trained run with `collect` + `train` (tests/improve,
tests/training: ~15 s on a loaded 2-core box); these tests check the residual's mechanics, not
success, so the run here is a synthetic store (data/synthetic.py) labelled with connector D's spec,
the positioning setup and the ideal profile, plus an untrained, seeded `tiny` network as its best/
checkpoint with the run's dataset record: everything `evaluate --policy RUN` and `finetune-rl` read.
"""

from __future__ import annotations

import json

import pytest


@pytest.fixture(scope="session")
def tiny_run(tmp_path_factory):
    import torch

    from connector_bc.connectors import load_connector, spec_attrs
    from connector_bc.data.synthetic import write_synthetic_store
    from connector_bc.policy.presets import get_preset
    from connector_bc.policy.runtime import BCPolicy
    from connector_bc.sim.realism import realism_attrs, resolve_realism
    from connector_bc.training.trainer import DATASET_FILE, dataset_record

    root = tmp_path_factory.mktemp("finetune")
    attrs = {"connector": "D", **spec_attrs(load_connector("D")), "setup": "positioning", **realism_attrs(resolve_realism("ideal"))}
    store = write_synthetic_store(root / "data.zarr", n_train=2, n_val=1, image_size=32, attrs=attrs)
    run = root / "run"
    torch.manual_seed(0)
    BCPolicy(get_preset("tiny")).save(run / "best")
    (run / DATASET_FILE).write_text(json.dumps(dataset_record(store), indent=2))
    return run
