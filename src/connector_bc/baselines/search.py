"""What the stride and the spiral search share: the sensing, the motion primitives, the drop
detection, the rotation stepping, the insertion after the drop, and the config I/O.

What a rule-based baseline may know (docs/ARCHITECTURE.md):

- the socket's **nominal** pose: straight below the plug's start pose, at the start yaw, mouth
  plane at z = 0; not its actual offset, which is the tolerance. In the ``positioning`` setup the
  plug starts above the world origin and the stage moves the socket; in the ``car_door`` setup the
  socket is fixed and the start pose varies, which to a robot that only knows where it starts is
  the same uncertainty. (Taking the world origin as nominal there would hand the baseline the
  true socket pose.);
- the connector spec (plug size, clearance, chamfer, depth, tolerance region);
- ``obs["wrench"]``, the F/T reading in the tool frame;
- ``info["tcp_pose"]``, the robot's own forward kinematics (tip x, y, z, yaw in the world frame):
  proprioception that every rule-based system on a UR uses.

It never reads ``obs["image"]`` or ``info["privileged"]``.

Motion goes through the same force controller as BC: a target force moves the plug in free space
at 2 mm/s per N (20 mm/s at action 1 = 10 N), so a waypoint is tracked by a saturated P-law on the
position error, and a speed is a force.
"""

from __future__ import annotations

import dataclasses
import json
import math
from dataclasses import dataclass
from pathlib import Path
from typing import Any, ClassVar, Self

import numpy as np

from connector_bc.baselines.drop import DropConfig, DropDetector
from connector_bc.baselines.patterns import yaw_schedule
from connector_bc.connectors import ConnectorSpec
from connector_bc.sim.force_controller import ForceControllerConfig
from connector_bc.sim.frames import socket_to_tool_action

_ROBOT = ForceControllerConfig()  # the robot's controller settings: known to its integrator
MAX_FORCE = _ROBOT.max_force  # N at action 1
MAX_TORQUE = _ROBOT.max_torque  # N·m at action 1
SPEED_PER_ACTION = _ROBOT.free_speed_linear  # m/s in free space at action 1
YAW_SPEED_PER_ACTION = _ROBOT.free_speed_angular  # rad/s at action 1


@dataclass
class SearchConfig:
    """Parameters shared by both searches. SI units; ``None`` = derived from the connector spec
    when the controller is built (the resolved values are what ``to_json`` saves)."""

    hover: float = 2.0e-3
    """m above the mouth plane at which the plug approaches the first waypoint."""
    push_force: float = 5.0
    """N along the insertion axis while searching in contact."""
    insert_force: float = 6.0
    """N along the insertion axis once the drop is detected, until the success depth."""
    contact_fraction: float = 0.6
    """Contact = the axial reaction exceeds this fraction of the push."""
    position_saturation: float = 1.5e-3
    """m of lateral position error that commands the full lateral speed (the P-law's inverse gain)."""
    max_lateral_action: float = 1.0
    """Bound on the lateral target force while moving, in action units (1 = 10 N = 20 mm/s)."""
    axial_saturation: float = 1.0e-3
    """m of height error that commands the full axial speed (1 mm: about dead-beat at 20 Hz)."""
    arrive_tolerance: float = 0.25e-3
    """m: a waypoint counts as reached within this lateral distance."""
    yaw_saturation: float = math.radians(1.5)
    """rad of yaw error that commands the full yaw torque."""
    yaw_step: float = math.radians(2.5)
    """rad between the angles of the rotation stepping; 0 searches at the nominal yaw only."""
    yaw_half_range: float | None = None
    """rad, the largest |angle| searched; None: half the spec's yaw tolerance."""
    region_half_width: float | None = None
    """m, the lateral search region is ± this in x and y about the nominal pose; None: half the
    spec's lateral tolerance."""
    engage_depth: float = 0.2e-3
    """m below the mouth plane: the plug has partly entered the chamfer (found the socket
    laterally) and only the yaw holds it; a stall there starts the local yaw twist."""
    twist_rate: float = math.radians(10.0)
    """rad/s of the local yaw sweep when engaged and stalled: the plug turns, pushing, first the
    way the measured torque about the insertion axis points (the chamfer's aligning torque), to
    the edge of the yaw tolerance, then back to the other edge; 0 disables the twist."""
    drop_depth: float | None = None
    """m below the mouth plane that counts as a drop; None: chamfer + 0.5 mm (a plug on the
    chamfer never gets deeper than the chamfer)."""
    drop_confirm_steps: int = 2
    """Consecutive steps below ``drop_depth`` before the drop counts."""
    # The experts (sim/scripted.py, demos/expert*.py) have fields of these names too, in action units of
    # a privileged or a person's controller; these are the baseline's own (it reads only the wrench),
    # and the tuned configs (baselines/tuned/*.json) load them by name, so they stay apart.
    wiggle_force: float = 0.0
    """N, amplitude of the lateral sinusoidal wiggle overlaid while pushing."""
    wiggle_torque: float = 0.0
    """N·m, amplitude of the yaw wiggle overlaid while pushing."""
    wiggle_hz: float = 2.0
    """Hz of the wiggle."""
    stall_steps: int = 15
    """Steps without depth progress after the drop before a short back-off."""
    stall_progress: float = 0.1e-3
    """m of depth progress that counts as progress."""
    backoff_steps: int = 3
    """Steps of pulling back (at half the push force, about 0.25 mm per step) to free a jammed plug."""

    def __post_init__(self) -> None:
        positive = ("hover", "push_force", "insert_force", "position_saturation", "max_lateral_action",
                    "axial_saturation", "arrive_tolerance", "yaw_saturation", "wiggle_hz")
        for name in positive:
            if not getattr(self, name) > 0:
                raise ValueError(f"{type(self).__name__}.{name} = {getattr(self, name)}: must be > 0")
        for name in ("push_force", "insert_force"):
            if getattr(self, name) > MAX_FORCE:
                raise ValueError(f"{type(self).__name__}.{name} = {getattr(self, name)} N: the action "
                                 f"range allows at most {MAX_FORCE:g} N")
        if not 0 < self.contact_fraction < 1:
            raise ValueError(f"{type(self).__name__}.contact_fraction = {self.contact_fraction}: must be in (0, 1)")
        if self.max_lateral_action > 1:
            raise ValueError(f"{type(self).__name__}.max_lateral_action = {self.max_lateral_action}: must be <= 1")
        for name in ("yaw_step", "wiggle_force", "wiggle_torque"):
            if getattr(self, name) < 0:
                raise ValueError(f"{type(self).__name__}.{name} = {getattr(self, name)}: must be >= 0")
        for name in ("yaw_half_range", "region_half_width", "drop_depth"):
            value = getattr(self, name)
            if value is not None and not value >= 0:
                raise ValueError(f"{type(self).__name__}.{name} = {value}: must be >= 0 (or None)")
        if self.engage_depth < 0 or self.twist_rate < 0:
            raise ValueError(f"{type(self).__name__}: engage_depth and twist_rate must be >= 0")
        if self.drop_confirm_steps < 1 or self.stall_steps < 1 or self.backoff_steps < 0:
            raise ValueError(f"{type(self).__name__}: drop_confirm_steps and stall_steps must be >= 1, "
                             "backoff_steps >= 0")

    def resolve(self, spec: ConnectorSpec) -> Self:
        """A copy with every ``None`` replaced by its value for ``spec``."""
        t, s = spec.tolerance, spec.socket
        derived = {
            "yaw_half_range": t.yaw_range / 2,
            "region_half_width": t.lateral_range / 2,
            "drop_depth": s.chamfer + 0.5e-3,
        }
        derived.update(self._derived(spec))
        return dataclasses.replace(self, **{k: v for k, v in derived.items() if getattr(self, k) is None})

    def _derived(self, spec: ConnectorSpec) -> dict[str, float]:
        """Hook for the subclasses' spec-derived defaults."""
        return {}

    def to_dict(self) -> dict[str, Any]:
        return dataclasses.asdict(self)

    @classmethod
    def from_dict(cls, values: dict[str, Any]) -> Self:
        known = {f.name for f in dataclasses.fields(cls)}
        unknown = sorted(set(values) - known)
        if unknown:
            raise ValueError(f"{cls.__name__}: unknown field {unknown[0]!r}; known: {', '.join(sorted(known))}")
        return cls(**values)


def load_config_file(path: str | Path) -> dict[str, Any]:
    """The JSON that ``tune-baseline`` writes: ``{"policy": ..., "config": {...}, ...}``, or a bare
    config dict."""
    raw = json.loads(Path(path).read_text())
    return raw["config"] if "config" in raw else raw


class SearchController:
    """The Controller protocol (``reset``, ``select_action``) around a phase machine.

    Phases shared by both searches: ``insert`` (after the drop: push at ``insert_force`` with the
    lateral axes and the yaw compliant and the wiggle on, backing off briefly on a stall) and the
    rotation stepping (``next_yaw``). A subclass drives the search phases ``_phase_<name>``."""

    config_cls: ClassVar[type[SearchConfig]] = SearchConfig
    first_phase: ClassVar[str] = "approach"

    def __init__(self, spec: ConnectorSpec, config: SearchConfig | None = None, control_hz: float = 20.0):
        config = config if config is not None else self.config_cls()
        if not isinstance(config, self.config_cls):
            raise TypeError(f"{type(self).__name__}: config is a {type(config).__name__}; "
                            f"expected {self.config_cls.__name__}")
        self.spec = spec
        self.config = config.resolve(spec)
        self.dt = 1.0 / control_hz
        c = self.config
        self.yaws = yaw_schedule(c.yaw_step, c.yaw_half_range)
        self.drop = DropDetector(DropConfig(depth_threshold=c.drop_depth, confirm_steps=c.drop_confirm_steps))
        self._build_pattern()
        self.reset()

    # ------------------------------------------------------------------ construction helpers
    @classmethod
    def from_json(cls, path: str | Path, spec: ConnectorSpec) -> Self:
        """The controller with a config saved by ``tune-baseline`` (or ``to_json``)."""
        return cls(spec, cls.config_cls.from_dict(load_config_file(path)))

    def to_json(self, path: str | Path, **extra: Any) -> None:
        Path(path).parent.mkdir(parents=True, exist_ok=True)
        Path(path).write_text(json.dumps({**extra, "config": self.config.to_dict()}, indent=2))

    def _build_pattern(self) -> None:
        """Hook: precompute the lateral pattern from ``self.config``."""

    # ------------------------------------------------------------------ the Controller protocol
    def reset(self) -> None:
        self.t = 0
        self._nominal = (0.0, 0.0, 0.0)
        self.phase = self.first_phase
        self.phase_steps = 0
        self.yaw_index = 0
        self.drop.reset()
        self._last_push = 0.0  # N, the axial command of the previous step (for the drop detector)
        self._best_depth = -math.inf
        self._since_progress = 0
        self._reset_search()

    def _reset_search(self) -> None:
        """Hook: reset the subclass's pattern state."""

    def select_action(self, obs: dict, info: dict) -> np.ndarray:
        if "tcp_pose" not in info:
            raise KeyError(f"{type(self).__name__}: info has no 'tcp_pose' (the robot's own x, y, z, yaw); "
                           "the env or robot adapter must report it")
        x, y, z, yaw = (float(v) for v in info["tcp_pose"])
        if self.t == 0:  # the nominal socket pose: straight below where the plug starts
            self._nominal = (x, y, yaw)
        nx, ny, nyaw = self._nominal
        c, s = math.cos(nyaw), math.sin(nyaw)
        x, y = c * (x - nx) + s * (y - ny), -s * (x - nx) + c * (y - ny)  # into the nominal frame
        yaw -= nyaw
        wrench = np.asarray(obs["wrench"], dtype=float)
        self.t += 1
        self.pos = np.array([x, y])
        self.z, self.yaw, self.wrench = z, yaw, wrench
        if self.phase not in ("insert", "backoff") and self.drop.update(z, wrench[2], self._last_push):
            self._enter("insert")
        fx, fy, push, yaw_torque = getattr(self, f"_phase_{self.phase}")()
        self._last_push = push
        self.phase_steps += 1
        action = socket_to_tool_action((fx / MAX_FORCE, fy / MAX_FORCE), push / MAX_FORCE,
                                       yaw_torque / MAX_TORQUE, yaw)
        return np.clip(action, -1.0, 1.0)

    # ------------------------------------------------------------------ primitives (N, N·m out)
    def _enter(self, phase: str) -> None:
        self.phase, self.phase_steps = phase, 0
        on_enter = getattr(self, f"_enter_{phase}", None)
        if on_enter is not None:
            on_enter()

    @property
    def yaw_target(self) -> float:
        return self.yaws[self.yaw_index % len(self.yaws)]

    def depth(self) -> float:
        return -self.z  # below the nominal mouth plane z = 0

    def axial_reaction(self) -> float:
        return -float(self.wrench[2])

    def lateral_force(self) -> float:
        return math.hypot(float(self.wrench[0]), float(self.wrench[1]))

    def in_contact(self, push: float) -> bool:
        return self.axial_reaction() > self.config.contact_fraction * push

    def toward(self, target: np.ndarray, max_action: float | None = None,
               feedforward: np.ndarray | None = None) -> tuple[float, float]:
        """World-frame lateral force (N) of a saturated P-law toward ``target``."""
        c = self.config
        limit = c.max_lateral_action if max_action is None else max_action
        a = (np.asarray(target) - self.pos) / c.position_saturation
        if feedforward is not None:
            a = a + feedforward
        norm = float(np.hypot(*a))
        if norm > limit:
            a = a * (limit / norm)
        return float(a[0]) * MAX_FORCE, float(a[1]) * MAX_FORCE

    def hold_height(self, z_target: float) -> float:
        """Axial force (N, + pushes in) of a saturated P-law to a height above the mouth plane."""
        return float(np.clip((self.z - z_target) / self.config.axial_saturation, -1.0, 1.0)) * MAX_FORCE

    def turn_to(self, yaw_target: float) -> float:
        """Torque about the world z (N·m) of a saturated P-law to ``yaw_target``."""
        return float(np.clip((yaw_target - self.yaw) / self.config.yaw_saturation, -1.0, 1.0)) * MAX_TORQUE

    def arrived(self, target: np.ndarray) -> bool:
        return float(np.hypot(*(np.asarray(target) - self.pos))) < self.config.arrive_tolerance

    def yaw_aligned(self, tolerance: float = math.radians(0.3)) -> bool:
        return abs(self.yaw - self.yaw_target) < tolerance

    def wiggle(self) -> tuple[float, float, float]:
        """(fx, fy, torque) of the sinusoidal overlay: lateral along the plug's long side, yaw in
        quadrature."""
        c = self.config
        phase = 2 * math.pi * c.wiggle_hz * self.t * self.dt
        f = c.wiggle_force * math.sin(phase + math.pi / 2)
        return f * math.cos(self.yaw), f * math.sin(self.yaw), c.wiggle_torque * math.sin(phase)

    def next_yaw(self) -> None:
        """The lateral search of one angle is exhausted: step to the next angle (cycling)."""
        self.yaw_index += 1

    # ------------------------------------------------------------------ engaged: local yaw twist
    def engaged(self) -> bool:
        return self.depth() > self.config.engage_depth

    def start_twist(self) -> None:
        """Engaged on the chamfer but stalled: sweep the yaw in place, pushing."""
        c = self.config
        if c.twist_rate <= 0:
            self._after_twist()
            return
        # the environment's torque on the plug about the tool z (down) turns it about the world z
        # the other way; follow it first
        first = -1.0 if self.wrench[5] > 0 else 1.0
        self._twist_ref = self.yaw
        self._twist_ends = [first * c.yaw_half_range, -first * c.yaw_half_range]
        self._enter("twist")

    def _phase_twist(self) -> tuple[float, float, float, float]:
        c = self.config
        if not self._twist_ends or (not self.engaged() and self.phase_steps >= 4):
            self._after_twist()
            return 0.0, 0.0, c.push_force, 0.0
        end = self._twist_ends[0]
        step = c.twist_rate * self.dt
        if abs(end - self._twist_ref) <= step:
            self._twist_ref = end
            self._twist_ends.pop(0)
        else:
            self._twist_ref += math.copysign(step, end - self._twist_ref)
        wx, wy, _ = self.wiggle()
        return wx, wy, c.push_force, self.turn_to(self._twist_ref)

    def _after_twist(self) -> None:
        """Hook: the twist found nothing; continue the search."""
        self._resume_search()

    # ------------------------------------------------------------------ after the drop
    def _enter_insert(self) -> None:
        self._best_depth, self._since_progress = self.depth(), 0

    def _phase_insert(self) -> tuple[float, float, float, float]:
        c = self.config
        if self.depth() > self._best_depth + c.stall_progress:
            self._best_depth, self._since_progress = self.depth(), 0
        else:
            self._since_progress += 1
        if self._since_progress > c.stall_steps and c.backoff_steps > 0:
            self._enter("backoff")
            return self._phase_backoff()
        wx, wy, wt = self.wiggle()
        return wx, wy, c.insert_force, wt

    def _phase_backoff(self) -> tuple[float, float, float, float]:
        c = self.config
        if self.phase_steps >= c.backoff_steps:
            if self.depth() > c.drop_depth:
                self._enter("insert")
                return self._phase_insert()
            # pulled out of the cavity: resume the search where it was
            self.drop.reset()
            self._resume_search()
            return 0.0, 0.0, 0.0, 0.0
        return 0.0, 0.0, -0.5 * c.push_force, 0.0

    def _resume_search(self) -> None:
        """Hook: continue the search after the plug left the cavity."""
        self._enter(self.first_phase)
