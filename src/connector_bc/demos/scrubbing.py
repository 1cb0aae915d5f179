"""Demonstrator ``human-like-4``: a person with a person's sight who finds the mouth by sliding the
plug over the socket's face, as people do when they cannot see the hole (issue 37).

The error budget (issue 36, docs/results/budget/) found that the frozen ``hardware`` operator aims
from nearly the true pose (0.15 mm, 1°): a policy with the exact pose inserts 73 % of the car
door against 32 % for the product's BC. Its demos go straight in, guided by what the policy
cannot see. A person at the paper's cell sees the small housing from about half a metre, and
the mouth is hidden under the plug: they aim to about a millimetre
(``human-like-2-coarse-sight``'s 1 mm, 2°). That operator keeps human-like-2's search, which
twists and steps by half the clearance per jam; it inserted only 33 % of the car door and 15 %
of D itself (issue 36), because it never searches where its aim is wrong by a millimetre.

This one keeps every behaviour of ``human-like-2`` (demos/expert.py) and adds the search a
person uses without force feedback: when the plug stops **on the face** (it sits on the socket's
top, not in the chamfer), they keep it pressed lightly and slide it round and outwards about
where they believed the mouth was, watching for it to drop. They stop sliding the moment it drops,
aim where it now is, and push it home.

| behaviour | parameter | default | argument |
|---|---|---|---|
| the slide starts when a push stalls less than ``face_depth`` of the chamfer deep | ``face_depth`` | 0.3 | above it the chamfer holds the plug: the twist of human-like-2 applies |
| round and outwards: an Archimedean spiral about the believed centre, one turn out per ``pitch_fraction`` × (clearance + chamfer) | ``pitch_fraction`` | 1.0 | a person sees the mouth's size, and the capture zones of neighbouring turns then touch (the spiral search's pitch, baselines/spiral.py) |
| at a slow, watched speed | ``scrub_speed`` | 4 mm/s | a person slides a part to feel it catch at a few mm/s; 20 mm/s is the puck's full-deflection speed |
| pressing lightly | ``scrub_push`` | 0.25 (2.5 N) | human-like-2's push while it twists |
| out to ``reach_sigmas`` × the lateral bias σ | ``reach_sigmas`` | 3.0 | 3σ holds 99 % of a 2-D Gaussian aim error |
| it dropped: depth grew ``drop_depth`` × the chamfer since the slide began | ``drop_depth`` | 0.3 | what a person sees as the plug sinking |
| the slide found nothing: back off and look again (human-like-2's refocus) | | | |
| decides from what it has watched for a moment: whether the plug is over the mouth and still, slid off, or sinking, from an average of its percepts | ``judge_smoothing`` | 0.2 per step (a 0.25 s time constant) | with human-like-2's rule on each 50-ms percept, a 0.2-mm jitter reads as 4 mm/s of motion and a coarse-sighted operator never judges the plug still and aligned: human-like-2-coarse-sight hovered for all 300 steps in 9 of 20 D trials (issue 37's first probe). The hand still acts on each percept |

The slide is a feed-forward on the puck (the speed along the spiral) plus human-like-2's weak P
toward the spiral's point: a person's gain must stay low behind 200 ms of lag (expert.py's
crossover argument), so the motion itself comes from the hand's intent, not from the error.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass

import numpy as np

from connector_bc.baselines.patterns import archimedean_spiral
from connector_bc.baselines.search import SPEED_PER_ACTION
from connector_bc.demos.expert import (BACKOFF, COARSE_SIGHT, PUSH, TWIST, HumanLikeExpert, HumanLikeExpertConfig,
                                       operator_config)

NAME = "human-like-4"
SCRUB = "scrub"


@dataclass
class ScrubConfig:
    face_depth: float = 0.3
    pitch_fraction: float = 1.0
    scrub_speed: float = 4.0e-3
    scrub_push: float = 0.25
    reach_sigmas: float = 3.0
    drop_depth: float = 0.3
    judge_smoothing: float = 0.2

    def __post_init__(self) -> None:
        for name in ("pitch_fraction", "scrub_speed", "scrub_push", "reach_sigmas", "drop_depth"):
            if not getattr(self, name) > 0:
                raise ValueError(f"ScrubConfig.{name} = {getattr(self, name)}: must be > 0")
        if not 0 < self.judge_smoothing <= 1:
            raise ValueError(f"ScrubConfig.judge_smoothing = {self.judge_smoothing}: must be in (0, 1]")
        if not 0 < self.face_depth <= 1:
            raise ValueError(f"ScrubConfig.face_depth = {self.face_depth}: must be in (0, 1] (of the chamfer)")
        if self.scrub_speed > SPEED_PER_ACTION:
            raise ValueError(f"ScrubConfig.scrub_speed = {self.scrub_speed} m/s: above the puck's "
                             f"full-deflection speed {SPEED_PER_ACTION} m/s")


class ScrubbingExpert(HumanLikeExpert):
    """human-like-2 with the slide over the face (:class:`ScrubConfig`). ``scrubs`` counts the
    slides begun, ``drops`` those that ended with the plug in the mouth."""

    def __init__(self, spec, config: HumanLikeExpertConfig | None = None, scrub: ScrubConfig | None = None,
                 seed: int = 0, control_hz: float = 20.0):
        self.scrub = scrub or ScrubConfig()
        self._capture = spec.socket.clearance + spec.socket.chamfer  # the mouth's width, as a person sees it
        super().__init__(spec, config=config, seed=seed, control_hz=control_hz)

    def reset(self) -> None:
        super().reset()
        self._judged: np.ndarray | None = None
        self._judged_velocity = np.zeros(4)
        self.scrubs = 0
        self.drops = 0
        self._path = None

    def _start_scrub(self, depth: float) -> None:
        s, c = self.scrub, self.config
        reach = max(s.reach_sigmas * c.bias_lateral * self._bias_scale, self._capture)
        self._path = archimedean_spiral(s.pitch_fraction * self._capture, reach, s.scrub_speed * self.dt)
        self._feedforward = np.diff(self._path, axis=0, append=self._path[-1:]) / self.dt / SPEED_PER_ACTION
        self._origin = self._aim_offset.copy()  # about where the person believed the mouth was
        self._index = 0
        self._scrub_depth = depth
        self.phase = SCRUB
        self.scrubs += 1

    def _judge(self, seen: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """The pose and speed the person judges from their last percepts (``judge_smoothing``)."""
        a = self.scrub.judge_smoothing
        if self._judged is None:
            self._judged = np.asarray(seen, dtype=float).copy()
            return self._judged, self._judged_velocity
        previous = self._judged
        self._judged = (1 - a) * previous + a * np.asarray(seen, dtype=float)
        self._judged_velocity = (1 - a) * self._judged_velocity + a * (self._judged - previous) / self.dt
        return self._judged, self._judged_velocity

    def _update_phase(self, seen: np.ndarray, velocity: np.ndarray, depth: float) -> None:
        s, chamfer = self.scrub, self.spec.socket.chamfer
        seen, velocity = self._judge(seen)
        if self.phase == SCRUB:
            self._pushed = True
            if depth > self._scrub_depth + s.drop_depth * chamfer:
                # it dropped: aim where the plug now is and push it home (the walls guide it from here)
                self._aim_offset = np.asarray(seen[:2], dtype=float).copy()
                self.phase, self._best_depth, self._stalled = PUSH, depth, 0
                self.drops += 1
            elif self._index >= len(self._path) - 1:
                self._index = 0
                self._aim_offset = self._origin
                self._pushed = False
                self.phase, self._backoff = BACKOFF, self.config.backoff_steps
                self._after_jam()  # looks again, more carefully
            else:
                self._index += 1
                self._aim_offset = self._origin + self._path[self._index]
            return
        before = self.phase
        super()._update_phase(seen, velocity, depth)
        if before == PUSH and self.phase == TWIST and depth < s.face_depth * chamfer:
            self.twists -= 1  # not a twist: it sits on the face, so slide it instead
            self._start_scrub(depth)

    def _phase_command(self, fx: float, fy: float, approach_push: float, yaw_t: float):
        if self.phase != SCRUB:
            return super()._phase_command(fx, fy, approach_push, yaw_t)
        ff = self._feedforward[self._index]
        # the base's P toward the moving aim (fx, fy already point there) plus the hand's intended slide
        return fx + float(ff[0]), fy + float(ff[1]), self.scrub.scrub_push, yaw_t


def make_expert(env, seed: int = 0, scrub: ScrubConfig | None = None) -> ScrubbingExpert:
    """``human-like-4``: the profile's operator perception when its operator factor is on (under
    ``hardware-2`` a person's coarse sight, sim/realism.py), else human-like-2's with
    :data:`~connector_bc.demos.expert.COARSE_SIGHT`, so that the search is what it shows."""
    realism = getattr(env.unwrapped, "realism", None)
    if realism is not None and realism.operator.enabled:
        config = operator_config(realism.operator)
    else:
        config = dataclasses.replace(HumanLikeExpertConfig(), yaw_from_corners=False, **COARSE_SIGHT)
    return ScrubbingExpert(env.unwrapped.spec_connector, config=config, scrub=scrub, seed=seed)


__all__ = ["NAME", "SCRUB", "ScrubConfig", "ScrubbingExpert", "make_expert"]
