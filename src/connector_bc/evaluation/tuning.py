"""Coordinate search over a baseline's main parameters on validation start poses
(``connector-bc tune-baseline``; the command is in evaluation/commands.py).

The way an engineer tunes: start from the defaults, then vary one parameter at a time over a
small grid (``baselines.tuning.SEARCH_SPACES``), most important first, and keep a value when it
does better; stop when ``budget`` evaluations are spent. Each candidate is rolled out in the twin
by the evaluation runner, which is why the search is here and not in ``baselines/``: the baselines
are controllers, below evaluation, and the tuned configs they read are ``baselines.tuning``'s.

The validation poses are drawn from their own seed (``VALIDATION_SEED`` by default), never the
test seed of ``connector-bc evaluate`` (0), so a tuned baseline has not seen the test poses. The
defaults are evaluated first, so tuning never returns something that did worse on the
validation poses than the defaults. Candidates are ranked by success rate, then by the mean
steps of the successful trials.
"""

from __future__ import annotations

import dataclasses
import math
from typing import Any

import numpy as np

from connector_bc.baselines.search import SearchController
from connector_bc.baselines.tuning import SEARCH_SPACES, TEST_SEED, VALIDATION_SEED
from connector_bc.connectors import ConnectorSpec


def _rank(result: dict[str, Any]) -> tuple[float, float]:
    steps = result["mean_steps_success"]
    return (result["success_rate"], -(steps if steps is not None else math.inf))


def tune(kind: str, controller_cls: type[SearchController], spec: ConnectorSpec, setup: str, budget: int,
         trials: int = 20, seed: int = VALIDATION_SEED, progress: bool = False,
         realism: str | None = None) -> dict[str, Any]:
    """Spend ``budget`` evaluations of ``trials`` validation poses each, under the realism profile
    ``realism`` (default ideal); return the report with the best resolved config under ``"config"``."""
    from connector_bc.evaluation.runner import evaluate_controller, random_start_poses
    from connector_bc.sim.realism import resolve_realism

    profile = resolve_realism(realism)

    if seed == TEST_SEED:
        raise ValueError(f"tune: seed = {seed} is the test seed of `connector-bc evaluate`; "
                         "tune on validation poses from another seed")
    if budget < 1 or trials < 1:
        raise ValueError(f"tune: budget = {budget}, trials = {trials}: both must be >= 1")
    poses = random_start_poses(spec, trials, seed)
    space = {k: (v(spec) if callable(v) else v) for k, v in SEARCH_SPACES[kind].items()}
    rows: list[dict[str, Any]] = []

    def run(overrides: dict[str, Any]) -> dict[str, Any]:
        config = dataclasses.replace(controller_cls.config_cls(), **overrides)
        result = evaluate_controller(lambda s, cfg=config: controller_cls(s, cfg), spec, setup, poses,
                                     image_size=16, seed=seed, progress=progress, label=f"{kind} #{len(rows)}",
                                     realism=profile)
        rows.append({"overrides": dict(overrides), "success_rate": result["success_rate"],
                     "mean_steps_success": result["mean_steps_success"], "failures": result["failures"]})
        return result

    best = (_rank(run({})), 0, {})
    defaults = controller_cls(spec, controller_cls.config_cls()).config
    for name, values in space.items():
        for value in values:
            if len(rows) >= budget:
                break
            value = int(value) if isinstance(value, int | np.integer) else float(value)
            if math.isclose(float(best[2].get(name, getattr(defaults, name))), float(value)):
                continue
            trial = {**best[2], name: value}
            rank = _rank(run(trial))
            if rank > best[0]:
                best = (rank, len(rows) - 1, trial)
    _, best_index, best_overrides = best
    resolved = controller_cls(spec, dataclasses.replace(controller_cls.config_cls(), **best_overrides)).config
    return {
        "policy": kind,
        "connector": spec.name,
        "setup": setup,
        "realism": profile.spec,
        "realism_id": profile.values_id,
        "validation_seed": seed,
        "validation_trials": trials,
        "budget": budget,
        "best": best_index,
        "best_overrides": best_overrides,
        "best_success_rate": rows[best_index]["success_rate"],
        "best_mean_steps_success": rows[best_index]["mean_steps_success"],
        "candidates": rows,
        "config": resolved.to_dict(),
    }
