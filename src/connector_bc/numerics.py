"""The training numerics' version: one number that says which arithmetic trained a policy.

A change that leaves every config the same but moves the trained weights (an optimizer
implementation, a memory layout, a kernel, a library pin) changes what a cell key stands for:
before this version existed, a study reused cells trained by other numerics and reported them as
today's (the quickstart's 15/30 became 6/30 under an unchanged key; issue 39). So:

- every store (``collect``), run (``train_config.json``) and cell result records
  :data:`NUMERICS_VERSION`, and a BC cell's key holds it once it differs from 1, so that a bump
  re-keys new cells and the old ones stay readable beside them;
- a golden test (tests/training/test_numerics_golden.py) trains a tiny policy on a synthetic store
  and compares the checksum of its weights with :data:`GOLDEN`: a change that moves it fails until
  this version is bumped and the new checksum recorded.

| version | since | what trains |
|---|---|---|
| 0 | the first commit | per-parameter Adam, contiguous images (cells finished before 2e6519c) |
| 1 | 2e6519c, 2026-12-17 07:50 UTC | fused Adam and channels-last small_cnn input (68a63d7, 2e6519c) |

A record without the field is read by :func:`numerics_of`: version 1 when it finished after
version 1's commit, else 0. That dating is a lower bound on staleness, not a proof of sameness:
the quickstart gave 15/30 on 154b0d4 and 2965c54 (both version 1 by date) and 6/30 on a61fa63
(2026-12-20), so a change between them moved a result without a version; it is not bisected yet.
"""

from __future__ import annotations

import hashlib
from collections.abc import Mapping
from typing import Any

NUMERICS_VERSION = 1
"""Bump when the golden test's checksum moves (module docstring), and record the new one in GOLDEN."""
VERSION_SINCE: dict[int, str] = {1: "2026-12-17T07:50:06+0000"}
"""When each version's first commit landed (UTC), for records made before the field existed."""

GOLDEN: dict[int, dict[str, Any]] = {
    1: {"sha256": "fac08d5d267087ccdb6f1bfe1707d3a1df4e248487d7c414453868b427aa2ff3",
        "capability": "AVX2", "torch": "2.14.1+cu130",  # measured 2026-12-20 on the 2-core CI kind
        "fingerprint": [
            [-0.00047356845, 0.0589343028],
            [-0.000494982694, 0.0556916414],
            [-0.00474147601, 0.0297803792],
            [-0.000729841674, 0.0312961612],
            [-4.1648697e-05, 0.025074365],
            [0.00222170803, 0.0439680404],
            [7.47832855e-05, 0.132406256],
            [0.000184126326, 0.144244704],
            [-0.00390260041, 0.044388249],
            [0.000285560402, 0.0443350459],
            [-0.00750099257, 0.0439878476],
            [0.000549821617, 0.0441833352],
            [-0.110209367, 0.150314054],
            [-0.00355766752, 0.117336184],
            [-0.00248019501, 0.00313508646],
            [1.00023115, 1.00023115],
            [0.0103405491, 0.0586102675],
            [0.000991675111, 0.0610136244],
            [-0.00317750216, 0.00385331412],
            [0.995745614, 0.995745614],
            [0.00981012173, 0.00981012173],
        ]},
}
"""Per version: the golden run's weights checksum, on the CPU capability and torch it was measured
with (an exact checksum holds only there), and a per-tensor fingerprint for other CPUs."""


def numerics_of(record: Mapping[str, Any]) -> int:
    """The numerics version of a run's, cell's or store's record (module docstring)."""
    if "numerics" in record:
        return int(record["numerics"])
    finished = str(record.get("finished") or record.get("started") or "")
    since = VERSION_SINCE[1]
    return 1 if finished and _utc(finished) >= _utc(since) else 0


def _utc(stamp: str) -> str:
    """'2026-12-17T07:50:06+0000' -> a sortable UTC string (the records write %z offsets)."""
    from datetime import datetime, timezone

    return datetime.strptime(stamp, "%Y-%m-%dT%H:%M:%S%z").astimezone(timezone.utc).strftime("%Y%m%d%H%M%S")


def weights_checksum(tensors: Mapping[str, Any]) -> str:
    """sha256 over the named tensors' float32 bytes, in name order."""
    digest = hashlib.sha256()
    for name in sorted(tensors):
        digest.update(name.encode())
        digest.update(tensors[name].detach().to("cpu").float().contiguous().numpy().tobytes())
    return digest.hexdigest()


def weights_fingerprint(tensors: Mapping[str, Any]) -> list[list[float]]:
    """Per tensor in name order: mean and mean |w|, to compare across CPUs whose kernels round
    differently (a tolerance check, where the exact checksum cannot hold)."""
    out = []
    for name in sorted(tensors):
        t = tensors[name].detach().to("cpu").double()
        out.append([float(t.mean()), float(t.abs().mean())])
    return out


__all__ = ["GOLDEN", "NUMERICS_VERSION", "VERSION_SINCE", "numerics_of", "weights_checksum", "weights_fingerprint"]
