"""Detection of the drop into the cavity, from the insertion-axis position and the axial force.

While the plug rests on the socket's face (or on the chamfer) its tip stays within ``chamfer`` of
the mouth plane and the sensor reads the full push. When the plug drops into the cavity the tip
goes deeper than the chamfer, and on the way it moves freely: the axial reaction falls below the
push, or the depth keeps growing. The detector therefore asks for

1. depth below the mouth > ``depth_threshold`` for ``confirm_steps`` consecutive samples (a
   single glitch or a force spike at the surface does not count), and
2. evidence of motion into the cavity within the last ``window`` samples: a release of the axial
   reaction (below ``release_fraction`` × the push) or a depth still increasing by more than
   ``min_fall`` per sample. A plug that sits tilted on an edge, loaded at the full push and
   motionless, is not a drop.

Signs: ``z`` is the tip height in the world frame (m, up); ``fz`` is the measured tool-frame
reaction along the insertion axis (N), which reads about −F while pushing in with +F.
"""

from __future__ import annotations

from collections import deque
from dataclasses import dataclass


@dataclass
class DropConfig:
    depth_threshold: float  # m below the mouth plane
    confirm_steps: int = 2  # consecutive samples below the threshold
    window: int = 6  # samples in which the motion evidence must lie
    release_fraction: float = 0.6  # axial reaction below this fraction of the push = released
    min_fall: float = 0.05e-3  # m per sample of still-increasing depth

    def __post_init__(self) -> None:
        if not self.depth_threshold > 0:
            raise ValueError(f"DropConfig.depth_threshold = {self.depth_threshold}: must be > 0 (m below the mouth)")
        if self.confirm_steps < 1 or self.window < self.confirm_steps:
            raise ValueError(f"DropConfig: confirm_steps = {self.confirm_steps}, window = {self.window}: "
                             "need 1 <= confirm_steps <= window")
        if not 0 < self.release_fraction < 1:
            raise ValueError(f"DropConfig.release_fraction = {self.release_fraction}: must be in (0, 1)")


class DropDetector:
    def __init__(self, config: DropConfig, mouth_z: float = 0.0):
        self.config = config
        self.mouth_z = mouth_z
        self.reset()

    def reset(self) -> None:
        self._below = 0
        self._depths: deque[float] = deque(maxlen=self.config.window + 1)
        self._released: deque[bool] = deque(maxlen=self.config.window)

    def update(self, z: float, fz: float, push: float) -> bool:
        """Feed one sample; True when the plug has dropped into the cavity. ``push`` is the
        commanded push along the insertion axis (N, > 0 pushes in)."""
        c = self.config
        depth = self.mouth_z - z
        self._below = self._below + 1 if depth > c.depth_threshold else 0
        falling = bool(self._depths) and depth - self._depths[-1] > c.min_fall
        self._depths.append(depth)
        reaction = -fz  # > 0 while pressed against something below
        self._released.append(falling or push <= 0 or reaction < c.release_fraction * push)
        return self._below >= c.confirm_steps and any(self._released)
