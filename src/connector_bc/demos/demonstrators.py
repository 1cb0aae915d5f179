"""The registry of scripted demonstrators (``collect --demonstrator NAME``).

| name | module | what |
|---|---|---|
| ``human-like-1`` (default) | ``demos/expert_v1.py`` | the first human-like demonstrator; every committed result but issue 13's "after" cells came from it |
| ``human-like-2`` | ``demos/expert.py`` | damped crossover-model gains, settles before it pushes, twists then backs off and re-aligns with memory, never reads the wrench, yaw judged from the plug's corners (issue 13) |

The name is part of every study dataset's key (``experiments/cells.py``), so datasets of two
demonstrators never mix. ``human-like-2`` makes demos that look more like a person's, but BC
trained on them did worse in the twin (docs/results/table4), so it is not the default.
"""

from __future__ import annotations

import importlib

DEFAULT_DEMONSTRATOR = "human-like-1"
DEMONSTRATORS: dict[str, str] = {
    "human-like-1": "connector_bc.demos.expert_v1",
    "human-like-2": "connector_bc.demos.expert",
}


def check_demonstrator(name: str) -> str:
    if name not in DEMONSTRATORS:
        raise ValueError(f"--demonstrator {name!r}: known: {', '.join(DEMONSTRATORS)}")
    return name


def make_demonstrator(name: str, env, seed: int = 0):
    """A Controller (``reset``, ``select_action(obs, info)``) for ``env`` (may be wrapped)."""
    module = importlib.import_module(DEMONSTRATORS[check_demonstrator(name)])
    return module.make_expert(env, seed=seed)


__all__ = ["DEFAULT_DEMONSTRATOR", "DEMONSTRATORS", "check_demonstrator", "make_demonstrator"]
