"""Stride search with wiggle (the ERF 2025 approach the paper compares against).

1. Approach: move to the nominal pose at ``hover`` above the mouth plane, at the first search
   angle (yaw 0).
2. Push along the insertion axis with ``push_force``, the lateral axes compliant (target 0) and the
   wiggle overlaid, for ``dwell_steps`` of contact.
3. No drop: lift by ``lift``, stride to the next point of the raster (pitch ``pitch``) over the
   tolerance region, push again. With ``lift = 0`` the plug slides to the next point at
   ``slide_force`` instead.
4. The drop into the cavity (``drop.py``) switches to the insertion: push to depth with the wiggle.

When the raster of one angle is exhausted the yaw steps to the next angle (0, +s, -s, +2s, ...)
and the raster runs again.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import ClassVar

import numpy as np

from connector_bc.baselines.patterns import raster_waypoints
from connector_bc.baselines.search import SearchConfig, SearchController
from connector_bc.connectors import ConnectorSpec


@dataclass
class StrideConfig(SearchConfig):
    """Stride search. Defaults: what an engineer sets before any tuning, from the spec."""

    pitch: float | None = None
    """m between raster points; None: clearance + 2 × chamfer × 0.75. A blind push is captured
    within about ±(clearance/2 + chamfer) in x and y, so a pitch below clearance + 2 × chamfer
    leaves no gap; 0.75 is the engineer's margin for the yaw error."""
    lift: float = 0.4e-3
    """m lifted above the contact height for each stride; 0 slides in contact."""
    slide_force: float = 1.0
    """N of push while sliding (``lift = 0``)."""
    descend_distance: float = 0.5e-3
    """m from the next raster point at which the push starts; the rest of the stride is finished
    on the way down."""
    dwell_steps: int = 2
    """Steps in contact without depth progress (with wiggle) at each raster point before striding on."""
    push_timeout_steps: int = 12
    """Steps of pushing without contact before striding on anyway."""
    wiggle_force: float = 1.0
    wiggle_torque: float = 0.05
    wiggle_hz: float = 3.0

    def __post_init__(self) -> None:
        super().__post_init__()
        if self.pitch is not None and not self.pitch > 0:
            raise ValueError(f"StrideConfig.pitch = {self.pitch}: must be > 0 m (or None)")
        if self.lift < 0 or self.slide_force < 0:
            raise ValueError(f"StrideConfig: lift = {self.lift}, slide_force = {self.slide_force}: must be >= 0")
        if self.dwell_steps < 1 or self.push_timeout_steps < 1:
            raise ValueError("StrideConfig: dwell_steps and push_timeout_steps must be >= 1")

    def _derived(self, spec: ConnectorSpec) -> dict[str, float]:
        s = spec.socket
        return {"pitch": s.clearance + 0.75 * 2 * s.chamfer}


class StrideSearch(SearchController):
    config_cls: ClassVar[type[SearchConfig]] = StrideConfig
    config: StrideConfig

    def _build_pattern(self) -> None:
        c = self.config
        raster = raster_waypoints(c.region_half_width, c.region_half_width, c.pitch)  # (N, 2)
        # the nominal pose first (step 1 of the ERF procedure), then the raster
        self.waypoints = np.concatenate([np.zeros((1, 2)), raster])

    def _reset_search(self) -> None:
        self.index = 0
        self.contact_z = 0.0
        self._contact_steps = 0

    @property
    def waypoint(self) -> np.ndarray:
        return self.waypoints[self.index]

    def _advance(self) -> None:
        self.index += 1
        if self.index >= len(self.waypoints):
            self.index = 0
            self.next_yaw()
            # serpentine back over the same raster rather than jump across it; the nominal pose
            # (index 0) stays first
            self.waypoints = np.concatenate([self.waypoints[:1], self.waypoints[:0:-1]])

    # ------------------------------------------------------------------ phases: (fx, fy, push N, yaw N·m)
    def _phase_approach(self):
        fx, fy = self.toward(self.waypoint)
        z_ok = abs(self.z - self.config.hover) < 0.5e-3
        if self.arrived(self.waypoint) and z_ok and self.yaw_aligned():
            self._enter("push")
        return fx, fy, self.hold_height(self.config.hover), self.turn_to(self.yaw_target)

    def _enter_push(self) -> None:
        self._stalled = 0
        self._push_best = -math.inf
        self._touched = False

    def _phase_push(self):
        """Push with the lateral axes and the yaw compliant, wiggling, until contact without progress."""
        c = self.config
        contact = self.in_contact(c.push_force)
        if self.depth() > self._push_best + c.stall_progress:
            self._push_best, self._stalled = self.depth(), 0
        elif contact:
            self._stalled += 1
        self._touched |= contact
        if self._stalled >= c.dwell_steps or self.phase_steps >= c.push_timeout_steps:
            # the face the plug rests on; without contact, the nominal mouth plane
            self.contact_z = min(self.z, 0.0) if contact else 0.0
            if self.engaged():
                self.start_twist()
            else:
                self._advance()
                self._enter("stride")
        wx, wy, wt = self.wiggle()
        if not self._touched:
            # still descending: finish the stride on the way down
            fx, fy = self.toward(self.waypoint)
            return fx + wx, fy + wy, c.push_force, self.turn_to(self.yaw_target)
        return wx, wy, c.push_force, wt

    def _phase_stride(self):
        """Lift by ``lift`` (or slide at ``slide_force``) and move to the current waypoint."""
        c = self.config
        if c.lift > 0:
            z_target = self.contact_z + c.lift
            push = self.hold_height(z_target)
            # off the face: no friction holds the plug any more
            lifted = self.z > self.contact_z + 0.5 * c.lift or (
                self.z > self.contact_z + 0.05e-3 and not self.in_contact(c.push_force))
        else:
            push, lifted = c.slide_force, True
        fx, fy = self.toward(self.waypoint) if lifted else (0.0, 0.0)
        near = float(np.hypot(*(self.waypoint - self.pos))) < c.descend_distance
        if lifted and near and self.yaw_aligned(math.radians(0.5)):
            self._enter("push")
        return fx, fy, push, self.turn_to(self.yaw_target)

    def _after_twist(self) -> None:
        self.contact_z = min(self.z, 0.0)
        self._advance()
        self._enter("stride")

    def _resume_search(self) -> None:
        self.contact_z = min(self.z, 0.0)
        self._enter("stride")
