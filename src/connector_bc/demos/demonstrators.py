"""The registry of scripted demonstrators (``collect --demonstrator NAME``).

| name | module | what |
|---|---|---|
| ``human-like-1`` (default) | ``demos/expert_v1.py`` | the first human-like demonstrator; every committed result but issue 13's "after" cells came from it |
| ``human-like-2`` | ``demos/expert.py`` | damped crossover-model gains, settles before it pushes, twists then backs off and re-aligns with memory, never reads the wrench, yaw judged from the plug's corners (issue 13) |
| ``human-like-3`` | ``demos/expert_v1.py`` (``make_releasing_expert``) | human-like-1 that lets go of the twist in contact: the compliant wrist and the chamfer turn the plug, as a person's wrist does (issue 13) |
| ``human-like-1-dart`` | ``demos/perturbed.py`` (``make_dart_expert``) | human-like-1 whose executed action carries slow noise on fx, fy and tz while the store keeps its own action (DART): demos that show the way back from the drift BC falls into (issue 13) |
| ``human-like-2-coarse-sight`` | ``demos/expert.py`` (``make_coarse_sight_expert``) | human-like-2 with a person's coarse sight of a small housing from a metre (1 mm, 2° bias): it must search by feel (issue 36) |
| ``human-like-2-clean-labels`` | ``demos/expert.py`` (``make_clean_label_expert``) | human-like-2's very demos, but the store keeps its action before the per-step jitter and the tremor: what the label noise costs (issue 36) |
| ``human-like-2-descend-first`` | ``demos/expert.py`` (``make_descend_first_expert``) | human-like-2 that brings the plug straight down to 3 mm above the mouth before it aligns: its corrections happen where the policy's 45° camera resolves the offset (issue 37) |
| ``human-like-4`` | ``demos/scrubbing.py`` | human-like-2 that judges from a moment's look and, when the plug stops on the socket's face, slides it round and outwards until it drops: a person who aims to a millimetre; ``hardware-2``'s operator (issue 37) |
| ``spiral`` | ``baselines/spiral.py`` (``make_demonstrator``) | the spiral search as a robot program: blind (F/T and its own TCP pose), so only a policy with the own-motion input can follow it (issue 36) |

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
    "human-like-3": "connector_bc.demos.expert_v1:make_releasing_expert",
    "human-like-1-dart": "connector_bc.demos.perturbed:make_dart_expert",
    "human-like-2-coarse-sight": "connector_bc.demos.expert:make_coarse_sight_expert",
    "human-like-2-clean-labels": "connector_bc.demos.expert:make_clean_label_expert",
    "human-like-2-descend-first": "connector_bc.demos.expert:make_descend_first_expert",
    "human-like-4": "connector_bc.demos.scrubbing",
    # a robot program, not a person: it reads the wrench as any search does, so it is not in READS_WRENCH
    "spiral": "connector_bc.baselines.spiral:make_demonstrator",
}
"""name -> ``module`` (its ``make_expert``) or ``module:factory``; a factory takes ``(env, seed)``."""
READS_WRENCH = {"human-like-1", "human-like-3", "human-like-1-dart"}
"""Demonstrators that detect jams from the F/T wrench: refused when the operator factor is on."""


def check_demonstrator(name: str) -> str:
    if name not in DEMONSTRATORS:
        raise ValueError(f"--demonstrator {name!r}: known: {', '.join(DEMONSTRATORS)}")
    return name


def make_demonstrator(name: str, env, seed: int = 0):
    """A Controller (``reset``, ``select_action(obs, info)``) for ``env`` (may be wrapped)."""
    module_name, _, factory = DEMONSTRATORS[check_demonstrator(name)].partition(":")
    realism = getattr(env.unwrapped, "realism", None)
    if name in READS_WRENCH and realism is not None and realism.operator.enabled:
        raise ValueError(f"--demonstrator {name!r} reads the F/T wrench, which a SpaceMouse user never feels; "
                         f"under --realism {realism.spec} (operator factor on) use {', '.join(sorted(set(DEMONSTRATORS) - READS_WRENCH))}")
    return getattr(importlib.import_module(module_name), factory or "make_expert")(env, seed=seed)


PROFILE_DEMONSTRATORS = {"hardware-2": "human-like-4"}
"""A profile whose operator is a different person: its default demonstrator (sim/realism.py)."""


def default_demonstrator(realism) -> str:
    """The default for a realism profile: its own (:data:`PROFILE_DEMONSTRATORS`) when its operator
    factor is on, else ``human-like-2`` when the operator factor is on (a person who feels no
    force), else ``DEFAULT_DEMONSTRATOR``."""
    if not realism.operator.enabled:
        return DEFAULT_DEMONSTRATOR
    return PROFILE_DEMONSTRATORS.get(realism.name, "human-like-2")


__all__ = ["DEFAULT_DEMONSTRATOR", "DEMONSTRATORS", "PROFILE_DEMONSTRATORS", "READS_WRENCH", "check_demonstrator", "default_demonstrator",
           "make_demonstrator"]
