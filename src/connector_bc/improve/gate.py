"""Who holds the puck: the gates of ``rollout.run_episode`` (HG-DAgger, issue 16).

Both gates satisfy ``rollout.Gate``: ``reset()`` per episode, ``decide(obs, info, action)`` per
step (None: the policy's action goes; else the operator's), and ``events`` (one dict per take-over).

## The twin: :class:`TwinOperatorGate`
The operator is the human-like demonstrator (``human-like-2``, demos/expert.py) watching the policy.
It watches what a person at the cell sees: the plug's pose, seen ``lag_steps`` late (its
reaction lag; under a profile with the operator factor on, that factor's) with its per-episode
bias and per-step jitter. It never reads the wrench, except for one signal: a force near the
limit, which stands in for the robot's own protective stop (a person hears the robot strain or
sees the pendant warn). It takes over at the first of these rules (:class:`TwinGateConfig`):

| rule (``reason``) | what the person sees | default |
|---|---|---|
| ``force`` | the measured force (or the robot's peak since the last step) near the limit | > 0.8 x the 50 N limit |
| ``no_progress`` | the plug gets no closer to inserted (lateral offset + height above the inserted depth) | < 0.5 mm closer in 40 steps (2 s) |
| ``stopped_at_mouth`` | the plug stands still at the mouth | within 2 mm above the mouth (or in it, short of inserted), < 1 mm/s for 20 steps (1 s) |
| ``tilted_at_mouth`` | the plug arrives turned at the mouth | at the mouth with a yaw error > 3° for 10 steps (0.5 s) |
| ``drifting`` | the plug moves away from the mouth | 2 mm farther from the mouth's centre than the closest it has been this hold of the policy |

From then on the demonstrator drives, from a fresh start of its own (``reset()``: approach, settle,
push, twist, back off). It hands back once the plug is **aligned and entering**: at least
``min_hold_steps`` (0.5 s) after the take-over, the tip at least ``handback_depth`` (0.5) of the
chamfer into the mouth, ``handback_progress`` (0.5 mm) deeper than at the take-over, and the yaw
error under ``handback_yaw`` (2°): from there the walls guide the plug. Otherwise it drives to the
end. After a hand-back every tracker starts over: the policy gets a fresh 2 s.

## The UR: :class:`SpaceMouseGate`
A SpaceMouse deflection beyond ``deadzone`` (0.1 of full scale, on any axis) takes over at once;
``rest_s`` (0.5 s) with every axis inside the dead zone hands back. While the operator holds the
puck, its action is the teleop mapping of ``demos/teleop.py`` (its own dead zone, signs and gains),
the rest steps included (the operator chose to hold still: those steps are labelled ``operator``).
"""

from __future__ import annotations

import math
from collections import deque
from dataclasses import dataclass
from typing import Any

import numpy as np

TAKEOVER_REASONS = ("force", "no_progress", "stopped_at_mouth", "tilted_at_mouth", "drifting", "spacemouse")


@dataclass(frozen=True)
class TwinGateConfig:
    """The twin operator's take-over and hand-back rule (module docstring's table)."""

    force_fraction: float = 0.8
    """Take over when the force exceeds this fraction of the limit (the only wrench signal)."""
    stall_steps: int = 40
    """No progress for this many steps (2 s at 20 Hz) takes over."""
    stall_progress: float = 0.5e-3
    """Progress is getting this much closer to inserted, m."""
    mouth_zone: float = 2.0e-3
    """"At the mouth": the tip at most this high above the mouth (or in it, short of inserted), m."""
    still_speed: float = 1.0e-3
    """Below this lateral + axial speed the plug is "stopped", m/s."""
    still_steps: int = 20
    """Stopped at the mouth for this many steps (1 s) takes over."""
    tilt_yaw: float = math.radians(3.0)
    """A yaw error above this at the mouth is "tilted", rad."""
    tilt_steps: int = 10
    """Tilted at the mouth for this many steps (0.5 s) takes over."""
    drift_margin: float = 2.0e-3
    """Farther from the mouth's centre than the closest so far by this much is "drifting", m."""
    min_hold_steps: int = 10
    """The operator drives at least this many steps (0.5 s) before it hands back."""
    handback_depth: float = 0.5
    """Hand back only with the tip this fraction of the chamfer into the mouth."""
    handback_progress: float = 0.5e-3
    """... and this much deeper than at the take-over, m."""
    handback_yaw: float = math.radians(2.0)
    """... and a yaw error below this, rad."""

    def __post_init__(self) -> None:
        if not 0 < self.force_fraction <= 1:
            raise ValueError(f"TwinGateConfig.force_fraction = {self.force_fraction}: must be in (0, 1]")
        for name in ("stall_steps", "still_steps", "tilt_steps", "min_hold_steps"):
            if getattr(self, name) < 1:
                raise ValueError(f"TwinGateConfig.{name} = {getattr(self, name)}: must be >= 1")
        for name in ("stall_progress", "mouth_zone", "still_speed", "tilt_yaw", "drift_margin", "handback_yaw"):
            if not getattr(self, name) > 0:
                raise ValueError(f"TwinGateConfig.{name} = {getattr(self, name)}: must be > 0")
        if self.handback_depth < 0 or self.handback_progress < 0:
            raise ValueError("TwinGateConfig.handback_depth and handback_progress must be >= 0")


class _Watcher:
    """What the person has seen since the policy last got the puck."""

    def __init__(self, step: int) -> None:
        self.start = step
        self.best_remaining = math.inf
        self.best_step = step
        self.closest = math.inf
        self.still = 0
        self.tilted = 0


class TwinOperatorGate:
    """The human-like demonstrator watching the policy in the twin (module docstring).

    ``operator``: a ``demos.expert.HumanLikeExpert`` (``make_demonstrator("human-like-2", env)``,
    which takes the realism profile's operator factor); its config gives the watcher's lag,
    perception bias and jitter. Reads ``info["privileged"]["relative_pose"]`` (the twin only).
    """

    def __init__(self, operator: Any, spec: Any, config: TwinGateConfig | None = None, *, seed: int = 0,
                 force_limit: float = 50.0, control_hz: float = 20.0) -> None:
        self.operator = operator
        self.spec = spec
        self.config = config or TwinGateConfig()
        self.force_limit = force_limit
        self.dt = 1.0 / control_hz
        self._seed = seed
        self._episode = 0
        self.events: list[dict[str, Any]] = []
        self.reset()

    # -- perception -------------------------------------------------------------------------
    def _sigmas(self) -> tuple[float, float, float, float]:
        c = self.operator.config
        if getattr(c, "yaw_from_corners", False):
            half = self.spec.plug.width / 2
            return c.bias_lateral, c.jitter_lateral, math.atan(c.bias_lateral / half), math.atan(c.jitter_lateral / half)
        return c.bias_lateral, c.jitter_lateral, c.bias_yaw, c.jitter_yaw

    def reset(self) -> None:
        self.rng = np.random.default_rng([self._seed, self._episode, 16])
        self._episode += 1
        bias_l, _, bias_y, _ = self._sigmas()
        self._bias = np.array([*self.rng.normal(0, bias_l, 2), 0.0, self.rng.normal(0, bias_y)])
        lag = int(getattr(self.operator.config, "lag_steps", 0))
        self._seen: deque[np.ndarray] = deque(maxlen=lag + 2)
        self._lag = lag
        self._speed = 0.0
        self.step = 0
        self.holding = False
        self._held = 0
        self._takeover_depth = 0.0
        self._watch = _Watcher(0)
        self.events = []

    def _perceive(self, true_pose: np.ndarray) -> np.ndarray:
        _, jitter_l, _, jitter_y = self._sigmas()
        jitter = np.array([*self.rng.normal(0, jitter_l, 2), 0.0, self.rng.normal(0, jitter_y)])
        self._seen.append(np.asarray(true_pose, dtype=float) + self._bias + jitter)
        i = max(0, len(self._seen) - 1 - self._lag)
        if i >= 1:
            raw = float(np.linalg.norm(self._seen[i][:3] - self._seen[i - 1][:3])) / self.dt
            self._speed = 0.5 * self._speed + 0.5 * raw  # judged over a few frames
        return self._seen[i]

    # -- the rule ---------------------------------------------------------------------------
    def _takeover_reason(self, seen: np.ndarray, obs: dict, info: dict) -> str | None:
        c, w = self.config, self._watch
        force = max(float(np.linalg.norm(np.asarray(obs["wrench"], dtype=float)[:3])),
                    float(info.get("peak_force", 0.0)))
        if force > c.force_fraction * self.force_limit:
            return "force"
        x, y, z, yaw = seen
        lateral = math.hypot(x, y)
        remaining = lateral + abs(z + self.spec.success_depth)
        if remaining < w.best_remaining - c.stall_progress:
            w.best_remaining, w.best_step = remaining, self.step
        elif self.step - w.best_step >= c.stall_steps:
            return "no_progress"
        at_mouth = z < c.mouth_zone
        w.still = w.still + 1 if at_mouth and self._speed < c.still_speed else 0
        if w.still >= c.still_steps:
            return "stopped_at_mouth"
        w.tilted = w.tilted + 1 if at_mouth and abs(yaw) > c.tilt_yaw else 0
        if w.tilted >= c.tilt_steps:
            return "tilted_at_mouth"
        distance = math.hypot(lateral, max(z, 0.0))
        w.closest = min(w.closest, distance)
        if distance > w.closest + c.drift_margin:
            return "drifting"
        return None

    def _aligned_and_entering(self, seen: np.ndarray) -> bool:
        c = self.config
        depth = -float(seen[2])
        return (self._held >= c.min_hold_steps and depth >= c.handback_depth * self.spec.socket.chamfer
                and depth >= self._takeover_depth + c.handback_progress and abs(float(seen[3])) < c.handback_yaw)

    def decide(self, obs: dict, info: dict, action: np.ndarray) -> np.ndarray | None:
        seen = self._perceive(info["privileged"]["relative_pose"])
        if self.holding and self._aligned_and_entering(seen):
            self.holding = False
            self.events[-1]["handback"] = self.step
            self._watch = _Watcher(self.step)
        elif not self.holding:
            reason = self._takeover_reason(seen, obs, info)
            if reason is not None:
                self.holding, self._held, self._takeover_depth = True, 0, -float(seen[2])
                self.events.append({"step": self.step, "reason": reason, "handback": None})
                self.operator.reset()  # the person starts their own approach from where the plug is
        self.step += 1
        if not self.holding:
            return None
        self._held += 1
        return self.operator.select_action(obs, info)


@dataclass(frozen=True)
class SpaceMouseGateConfig:
    """The UR's gate: a deflection beyond ``deadzone`` takes over, ``rest_s`` of rest hands back."""

    deadzone: float = 0.1
    """Fraction of full scale on any axis that takes over (above the teleop's own 0.05, so that
    brushing the puck does not)."""
    rest_s: float = 0.5
    """Seconds with every axis inside the dead zone that hand back."""
    control_hz: float = 20.0

    def __post_init__(self) -> None:
        if not 0 < self.deadzone < 1:
            raise ValueError(f"SpaceMouseGateConfig.deadzone = {self.deadzone}: must be in (0, 1)")
        if not self.rest_s > 0 or not self.control_hz > 0:
            raise ValueError(f"SpaceMouseGateConfig: rest_s = {self.rest_s}, control_hz = {self.control_hz}: "
                             "must be > 0")

    @property
    def rest_steps(self) -> int:
        return max(1, math.ceil(self.rest_s * self.control_hz - 1e-9))


class SpaceMouseGate:
    """A person with a SpaceMouse beside the UR (module docstring). ``device``: a
    ``demos.teleop.SpaceMouseController`` (``read_axes`` and ``to_action``)."""

    def __init__(self, device: Any, config: SpaceMouseGateConfig | None = None) -> None:
        self.device = device
        self.config = config or SpaceMouseGateConfig()
        self.events: list[dict[str, Any]] = []
        self.reset()

    def reset(self) -> None:
        self.step = 0
        self.holding = False
        self._rest = 0
        self.events = []

    def decide(self, obs: dict, info: dict, action: np.ndarray) -> np.ndarray | None:
        values, _ = self.device.read_axes()
        deflected = bool(np.max(np.abs(values)) > self.config.deadzone)
        if deflected:
            if not self.holding:
                self.holding = True
                self.events.append({"step": self.step, "reason": "spacemouse", "handback": None})
            self._rest = 0
        elif self.holding:
            self._rest += 1
            if self._rest >= self.config.rest_steps:
                self.holding = False
                self.events[-1]["handback"] = self.step
        self.step += 1
        return self.device.to_action(values) if self.holding else None


__all__ = ["SpaceMouseGate", "SpaceMouseGateConfig", "TAKEOVER_REASONS", "TwinGateConfig", "TwinOperatorGate"]
