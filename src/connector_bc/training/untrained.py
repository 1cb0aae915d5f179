"""An untrained run: for tests and benchmarks that measure mechanics or cost, not success.

A synthetic store (data/synthetic.py) labelled with a real connector's spec, a setup and a realism
profile, and a seeded, untrained network of a policy config as the run's ``best/`` checkpoint, with
the run's dataset record: everything ``evaluate --policy RUN`` and ``finetune-rl`` read, in about a
second instead of a `collect` + `train`. The network's cost per step is that of a trained one.
"""

from __future__ import annotations

import json
from pathlib import Path


def write_untrained_run(out: str | Path, config=None, *, connector: str = "D", setup: str | None = None,
                        realism: str = "ideal", seed: int = 0) -> Path:
    """The run folder ``out`` (created): ``out/best``, ``out/dataset.json`` and ``out/data.zarr``.
    ``config``: a PolicyConfig (default the ``tiny`` preset); its image size is the store's."""
    import torch

    from connector_bc.connectors import default_setup, load_connector, spec_attrs
    from connector_bc.data.synthetic import write_synthetic_store
    from connector_bc.policy.presets import get_preset
    from connector_bc.policy.runtime import BCPolicy
    from connector_bc.sim.realism import realism_attrs, resolve_realism
    from connector_bc.training.trainer import DATASET_FILE, dataset_record

    out = Path(out)
    config = config or get_preset("tiny")
    spec = load_connector(connector)
    attrs = {"connector": spec.name, **spec_attrs(spec), "setup": setup or default_setup(spec.name),
             **realism_attrs(resolve_realism(realism))}
    store = write_synthetic_store(out / "data.zarr", n_train=2, n_val=1, image_size=config.image_size, attrs=attrs)
    torch.manual_seed(seed)
    BCPolicy(config).save(out / "best")
    (out / DATASET_FILE).write_text(json.dumps(dataset_record(store), indent=2))
    return out


__all__ = ["write_untrained_run"]
