"""Spiral search: an Archimedean spiral r = a + b·θ in the mouth plane, in contact.

1. Approach the nominal pose at ``hover``, at the first search angle, and push until contact.
2. Slide along the spiral (pitch ``pitch`` = clearance + chamfer by default, so the capture zones
   of neighbouring turns overlap) at a constant ``speed``, pushing with ``push_force``: the
   reference advances one sample per step and a P-law with a velocity feed-forward tracks it.
3. Stop when the plug starts to enter (the tip sinks below ``engage_depth``) or the lateral force
   exceeds ``lateral_force_limit`` (an edge caught): push in place with the lateral axes compliant
   for ``stop_steps``; still engaged but stalled, sweep the yaw (the shared twist); otherwise
   resume the spiral.
4. The same drop detection and insertion as the stride search. When the spiral reaches
   ``r_max`` the yaw steps to the next angle and the spiral starts again from the centre.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import ClassVar

import numpy as np

from connector_bc.baselines.patterns import archimedean_spiral
from connector_bc.baselines.search import SPEED_PER_ACTION, SearchConfig, SearchController
from connector_bc.connectors import ConnectorSpec


@dataclass
class SpiralConfig(SearchConfig):
    """Spiral search. Defaults: the typical published parameters (5 N push, 10 mm/s)."""

    pitch: float | None = None
    """m between turns; None: clearance + chamfer."""
    speed: float = 10.0e-3
    """m/s along the spiral."""
    start_radius: float = 0.0
    """m, a in r = a + b·θ."""
    r_max: float | None = None
    """m, the spiral ends here; None: the corner of the search region (half width × √2)."""
    lateral_force_limit: float = 6.0
    """N of lateral reaction that stops the spiral. Published values (~15 N) are for position-
    controlled arms; under force control the lateral reaction cannot exceed the lateral target
    (here at most ``max_lateral_action`` × 10 N), so the limit sits above the sliding friction
    (about 0.3 × push) and below the target that tracking lag reaches when an edge blocks it."""
    stop_steps: int = 4
    """Steps of pushing in place, lateral axes compliant, after a stop."""

    def __post_init__(self) -> None:
        super().__post_init__()
        for name in ("pitch", "r_max"):
            value = getattr(self, name)
            if value is not None and not value > 0:
                raise ValueError(f"SpiralConfig.{name} = {value}: must be > 0 m (or None)")
        if not self.speed > 0 or self.speed > SPEED_PER_ACTION:
            raise ValueError(f"SpiralConfig.speed = {self.speed} m/s: must be in (0, {SPEED_PER_ACTION}] "
                             "(the free-space speed at full action)")
        if self.start_radius < 0 or not self.lateral_force_limit > 0 or self.stop_steps < 1:
            raise ValueError("SpiralConfig: start_radius must be >= 0, lateral_force_limit > 0, stop_steps >= 1")

    def _derived(self, spec: ConnectorSpec) -> dict[str, float]:
        s, t = spec.socket, spec.tolerance
        half = self.region_half_width if self.region_half_width is not None else t.lateral_range / 2
        return {"pitch": s.clearance + s.chamfer, "r_max": half * math.sqrt(2)}


class SpiralSearch(SearchController):
    config_cls: ClassVar[type[SearchConfig]] = SpiralConfig
    config: SpiralConfig

    def _build_pattern(self) -> None:
        c = self.config
        self.path = archimedean_spiral(c.pitch, c.r_max, c.speed * self.dt, r0=c.start_radius)  # (N, 2)
        self._feedforward = np.diff(self.path, axis=0, append=self.path[-1:]) / self.dt / SPEED_PER_ACTION

    def _reset_search(self) -> None:
        self.index = 0

    # ------------------------------------------------------------------ phases: (fx, fy, push N, yaw N·m)
    def _phase_approach(self):
        start = self.path[0]
        fx, fy = self.toward(start)
        if self.arrived(start) and abs(self.z - self.config.hover) < 0.5e-3 and self.yaw_aligned():
            self._enter("descend")
        return fx, fy, self.hold_height(self.config.hover), self.turn_to(self.yaw_target)

    def _phase_descend(self):
        c = self.config
        if self.in_contact(c.push_force):
            self._enter("spiral")
        fx, fy = self.toward(self.path[self.index])
        return fx, fy, c.push_force, self.turn_to(self.yaw_target)

    def _phase_spiral(self):
        c = self.config
        if self.index >= len(self.path) - 1:
            # this angle's spiral is exhausted: next angle, from the centre
            self.index = 0
            self.next_yaw()
            self._enter("approach")
            return 0.0, 0.0, self.hold_height(c.hover), 0.0
        if self.phase_steps > 2 and (self.engaged() or self.lateral_force() > c.lateral_force_limit):
            self._enter("stop")
            return self._phase_stop()
        self.index += 1
        fx, fy = self.toward(self.path[self.index], feedforward=self._feedforward[self.index])
        return fx, fy, c.push_force, self.turn_to(self.yaw_target)

    def _phase_stop(self):
        c = self.config
        if self.phase_steps >= c.stop_steps:
            if self.engaged():
                self.start_twist()
            else:
                self._enter("spiral")
        wx, wy, wt = self.wiggle()
        return wx, wy, c.push_force, wt

    def _after_twist(self) -> None:
        self._enter("spiral")

    def _resume_search(self) -> None:
        self._enter("descend")


def make_demonstrator(env, seed: int = 0) -> SpiralSearch:
    """The ``spiral`` demonstrator (demos/demonstrators.py): the search as a robot program that
    records demos, blind (F/T and its own TCP pose only; issue 36). It has no randomness of its
    own, so ``seed`` is unused."""
    return SpiralSearch(env.unwrapped.spec_connector)
