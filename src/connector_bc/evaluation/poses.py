"""Start poses of an evaluation: drawn from a connector's tolerance region, and written as JSON.

Its own module so that the evaluation workers (``evaluation/parallel.py``) and the runner
(``evaluation/runner.py``, which re-exports both) import it without importing each other."""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np

from connector_bc.connectors import ConnectorSpec


def random_start_poses(spec: ConnectorSpec, trials: int, seed: int) -> np.ndarray:
    """``trials`` start poses drawn uniformly from the tolerance region with their own seed."""
    rng = np.random.default_rng(seed)
    return np.array([spec.tolerance.sample(rng) for _ in range(trials)])


def pose_to_dict(pose: Sequence[float]) -> dict[str, float]:
    return {"dx_mm": float(pose[0]) * 1e3, "dy_mm": float(pose[1]) * 1e3, "dz_mm": float(pose[2]) * 1e3,
            "dyaw_deg": math.degrees(float(pose[3]))}
