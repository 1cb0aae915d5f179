"""The scripted controllers on every connector and both setups: the twin's sanity table."""

from __future__ import annotations

from typing import Any

from connector_bc.connectors import available_connectors, load_connector
from connector_bc.evaluation.controllers import controller_factory
from connector_bc.evaluation.runner import evaluate_controller, random_start_poses

SETUP_NAMES = ("car_door", "positioning")


def scripted_table(policies: tuple[str, ...] = ("expert", "blind"), trials: int = 50, seed: int = 0,
                   connectors: list[str] | None = None, progress: bool = True, realism=None) -> list[dict[str, Any]]:
    rows = []
    for name in connectors or available_connectors():
        spec = load_connector(name)
        poses = random_start_poses(spec, trials, seed)
        for setup in SETUP_NAMES:
            for policy in policies:
                result = evaluate_controller(controller_factory(policy), spec, setup, poses, image_size=32,
                                             seed=seed, progress=progress, label=f"{policy} {name} {setup}",
                                             realism=realism)
                result.pop("episodes")
                rows.append({"policy": policy, "connector": name, "setup": setup, **result})
    return rows
