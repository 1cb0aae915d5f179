"""The baselines' tuned configs: where they live, the seeds they are tuned and tested on, and the
grid each parameter is searched over.

The search itself (``evaluation.tuning.tune``, ``connector-bc tune-baseline``) rolls candidates out
in the twin, so it lives in the evaluation layer above this package (docs/ARCHITECTURE.md); here is
only what a baseline and its readers need (``evaluate --policy stride-tuned``, the studies).

The validation poses are drawn from their own seed (``VALIDATION_SEED`` by default), never the
test seed of ``connector-bc evaluate`` (0), so a tuned baseline has not seen the test poses.
"""

from __future__ import annotations

import json
import math
from pathlib import Path
from typing import Any

VALIDATION_SEED = 20250  # != the test seed 0 of `connector-bc evaluate`
TEST_SEED = 0
TUNED_DIR = Path(__file__).parent / "tuned"

# name -> grid values, in the order they are tuned; a callable takes the spec
_MM, _DEG = 1e-3, math.radians(1.0)
SEARCH_SPACES: dict[str, dict[str, Any]] = {
    "stride": {
        # pitch = clearance + f · 2 · chamfer: f < 1 leaves no gap between capture zones
        "pitch": lambda spec: [spec.socket.clearance + f * 2 * spec.socket.chamfer for f in (0.6, 0.75, 0.9, 1.0)],
        "push_force": [3.0, 5.0, 7.0],
        "lift": [0.2 * _MM, 0.4 * _MM, 0.6 * _MM],
        "dwell_steps": [1, 2, 3],
        "wiggle_force": [0.0, 1.0, 2.0],
        "twist_rate": [0.0, 10 * _DEG, 20 * _DEG],
        "yaw_step": [2.5 * _DEG, 5.0 * _DEG],
    },
    "spiral": {
        "pitch": lambda spec: [spec.socket.clearance + f * spec.socket.chamfer for f in (0.8, 1.0, 1.3)],
        "speed": [6 * _MM, 10 * _MM, 15 * _MM],
        "push_force": [3.0, 5.0, 7.0],
        "lateral_force_limit": [4.0, 6.0, 15.0],
        "twist_rate": [0.0, 10 * _DEG, 20 * _DEG],
    },
}


def tuned_path(kind: str, connector: str, setup: str, directory: Path = TUNED_DIR, realism: str | None = None) -> Path:
    """The tuned config of (kind, connector, setup) under a realism profile: a search is tuned on
    the cell it runs on, so each profile has its own file. Under ideal the name has no suffix (the
    configs tuned before profiles existed); otherwise it carries the profile's values id, so a
    recalibrated profile never reads a config tuned under other values."""
    from connector_bc.sim.realism import resolve_realism

    profile = resolve_realism(realism)
    suffix = "" if profile.values_id == resolve_realism("ideal").values_id else "_" + profile.values_id.replace("@", "-")
    return Path(directory) / f"{kind}_{connector}_{setup}{suffix}.json"


def save_report(report: dict[str, Any], path: Path) -> None:
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(json.dumps(report, indent=2) + "\n")
