"""Privileged scripted controllers: the twin's stand-ins for a person.

``expert`` reads the true relative pose from ``info["privileged"]`` and aligns, inserts and
wiggles (the sinusoidal overlay of the paper); when the plug stops making progress it backs off
and re-aligns. ``blind`` pushes straight along the insertion axis. Both follow the Controller
protocol of docs/ARCHITECTURE.md: ``reset()`` and ``select_action(obs, info)``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from connector_bc.connectors import ConnectorSpec
from connector_bc.sim.frames import socket_to_tool_action


@dataclass
class ExpertConfig:
    """Gains in action units (1 = 10 N or 1 N·m) per metre or radian of error."""

    lateral_saturation: float = 1.5e-3  # m of lateral error for a full-scale action
    yaw_saturation: float = math.radians(1.5)  # rad of yaw error for a full-scale action
    hover: float = 1.0e-3  # m above the mouth while aligning
    axial_saturation: float = 2.0e-3  # m of height error for a full-scale action
    align_lateral: float = 0.35  # fraction of the chamfer: aligned enough to descend
    align_yaw: float = math.radians(0.8)  # rad
    push: float = 0.4  # action units along the insertion axis while inserting (4 N)
    wiggle_torque: float = 0.08  # action units (0.08 N·m) of the yaw wiggle
    wiggle_force: float = 0.05  # action units of the lateral wiggle
    wiggle_hz: float = 2.0
    stall_steps: int = 12  # steps without progress before backing off
    stall_progress: float = 0.1e-3  # m of depth progress that counts
    backoff_steps: int = 6


# demos/expert_v1.py (human-like-1) re-states this align / insert / back-off logic with a person's
# gains, lag and errors, rather than calling it: both make committed results (this one
# docs/results/scripted_50.txt, that one the default datasets), so neither may change with the other.
class ExpertController:
    def __init__(self, spec: ConnectorSpec, config: ExpertConfig | None = None, control_hz: float = 20.0):
        self.spec = spec
        self.config = config or ExpertConfig()
        self.dt = 1.0 / control_hz
        self.reset()

    def reset(self) -> None:
        self._t = 0
        self._best_depth = -np.inf
        self._since_progress = 0
        self._backoff = 0
        self._inserting = False

    def select_action(self, obs: dict, info: dict) -> np.ndarray:
        c = self.config
        dx, dy, dz, dyaw = (float(v) for v in info["privileged"]["relative_pose"])
        self._t += 1
        lateral = math.hypot(dx, dy)
        sat = c.lateral_saturation
        fx, fy = -np.clip(dx / sat, -1, 1), -np.clip(dy / sat, -1, 1)
        yaw_t = -float(np.clip(dyaw / c.yaw_saturation, -1, 1))
        depth = -dz
        aligned = lateral < c.align_lateral * self.spec.socket.chamfer and abs(dyaw) < c.align_yaw
        if depth > 0.5 * self.spec.socket.chamfer:
            aligned = True  # inside the mouth: the walls guide it; keep pushing
        if self._backoff > 0:
            self._backoff -= 1
            push = -0.6
            if self._backoff == 0:
                self._inserting = False
        elif aligned or self._inserting:
            self._inserting = True
            push = c.push
            if depth > self._best_depth + c.stall_progress:
                self._best_depth, self._since_progress = depth, 0
            else:
                self._since_progress += 1
            if self._since_progress > c.stall_steps:
                self._backoff, self._since_progress, self._best_depth = c.backoff_steps, 0, -np.inf
        else:
            # hold the hover height while aligning
            push = float(np.clip((dz - c.hover) / c.axial_saturation, -1, 1))
        if self._inserting and self._backoff == 0:
            phase = 2 * math.pi * c.wiggle_hz * self._t * self.dt
            yaw_t += c.wiggle_torque * math.sin(phase)
            fx += c.wiggle_force * math.sin(phase + math.pi / 2)
            # gentler lateral correction in contact: pressing a wall only adds friction
            fx, fy = 0.5 * fx, 0.5 * fy
        action = socket_to_tool_action((fx, fy), push, yaw_t, dyaw)
        return np.clip(action, -1, 1)


class BlindController:
    """Pushes straight along the insertion axis with a constant force; nothing else."""

    def __init__(self, spec: ConnectorSpec | None = None, push: float = 0.6):
        self.push = push

    def reset(self) -> None:
        pass

    def select_action(self, obs: dict, info: dict) -> np.ndarray:
        return np.array([0, 0, self.push, 0, 0, 0], dtype=np.float32)


class TurnedPushController:
    """A diagnostic (issue 13): aligns laterally on the true pose, aims the yaw ``yaw_error`` rad
    beside the truth, and once over the mouth pushes with ``push`` while the yaw servo either stays
    on its aim (``release=False``, as the demonstrators of the time did) or lets go (tz = 0), so
    that only the compliant wrist and the chamfer turn the plug."""

    def __init__(self, yaw_error: float, release: bool, push: float = 0.4):
        self.yaw_error, self.release, self.push = yaw_error, release, push
        self.reset()

    def reset(self) -> None:
        self._contact = False

    def select_action(self, obs: dict, info: dict) -> np.ndarray:
        dx, dy, dz, dyaw = (float(v) for v in info["privileged"]["relative_pose"])
        fx, fy = -float(np.clip(dx / 1.5e-3, -1, 1)), -float(np.clip(dy / 1.5e-3, -1, 1))
        aim = dyaw - self.yaw_error
        yaw_t = -float(np.clip(aim / math.radians(1.5), -1, 1))
        self._contact = self._contact or (math.hypot(dx, dy) < 0.2e-3 and abs(aim) < math.radians(0.3))
        if self._contact:
            push, fx, fy = self.push, 0.5 * fx, 0.5 * fy
            yaw_t = 0.0 if self.release else yaw_t
        else:
            push = float(np.clip((dz - 1e-3) / 2e-3, -1, 1))  # hover 1 mm above the mouth
        return np.clip(socket_to_tool_action((fx, fy), push, yaw_t, dyaw), -1, 1)


SCRIPTED = {"expert": ExpertController, "blind": BlindController}
