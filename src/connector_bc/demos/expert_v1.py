"""Demonstrator ``human-like-1``, the default: the first human-like scripted demonstrator, kept as
it was so that its datasets (and every committed cell made from them) stay reproducible. Its
SpaceMouse output step (:func:`puck_output`) is shared with ``human-like-2``, with the same
arithmetic: the same seeds give bit-identical actions.

Issue 13 found that its gain makes the plug swing through the target about 10 times per demo on
the small housings, and built ``human-like-2`` (``demos/expert.py``) with damped gains. Trained on
the damped demos, BC did worse, not better (the car door fell from 100 % to 30 %, seed 0; see
docs/results/table4), so this one stays the default until a demonstrator beats it.

The original docstring follows.

A human-like scripted demonstrator: the sim's stand-in for a person with a SpaceMouse.

The paper's operator takes about 120 steps (6 s) per insertion, up to 250 when the plug jams,
corrects jams and overlays a sinusoidal wiggle. The privileged expert of ``sim.scripted`` takes
about 35. This one wraps the same alignment logic and makes it human:

| behaviour | parameter | default |
|---|---|---|
| reaction lag: acts on the pose it saw a while ago | ``lag_steps`` | 3 steps (150 ms) |
| perception error: a per-episode bias and per-step jitter | ``bias_lateral``, ``jitter_lateral``, ``bias_yaw``, ``jitter_yaw`` | 0.08 mm, 0.05 mm, 0.25°, 0.1° (σ) |
| saturated deflection: rarely pushes the puck to its stop | ``max_deflection`` | 0.45 of full scale (4.5 N, 0.45 N·m) |
| smoothed deflection: hand + puck dynamics, a first-order lag | ``smoothing`` | 0.3 per step |
| careful approach: aims at a few mm, then slows down | ``lateral_saturation`` | 4 mm of error for full deflection |
| overshoot now and then, then recovers | ``overshoot_probability``, ``overshoot_gain`` | 0.35 of episodes, ×3 gain until the first crossing |
| wiggle: a sinusoid overlaid on the output | ``wiggle_force``, ``wiggle_torque``, ``wiggle_hz`` | 0.06, 0.06, 1.5 Hz |
| backs off and re-aligns when the wrench shows a jam | ``jam_force``, ``jam_steps``, ``backoff_steps`` | resisting Fz ≥ 60 % of the push with < 0.1 mm progress for 10 steps; 8 steps back |

Its randomness comes from its own seeded generator, so a demo is reproducible from
(start pose, env seed, expert seed).
"""

from __future__ import annotations

import math
from collections import deque
from dataclasses import dataclass

import numpy as np

from connector_bc.connectors import ConnectorSpec
from connector_bc.sim.frames import socket_to_tool_action


# human-like-2 (demos/expert.py) began as a copy of this config and controller and still repeats
# parts of them (these fields, __init__ and reset, the checks, the overshoot rule). They stay apart
# on purpose: this demonstrator is frozen, the datasets it made and the cells trained on them are
# committed, so nothing here may change with the other; only puck_output, whose arithmetic both
# must keep identical, is shared.
@dataclass
class HumanLikeExpertV1Config:
    lag_steps: int = 3
    bias_lateral: float = 0.08e-3
    jitter_lateral: float = 0.05e-3
    bias_yaw: float = math.radians(0.25)
    jitter_yaw: float = math.radians(0.1)
    max_deflection: float = 0.45
    smoothing: float = 0.3
    lateral_saturation: float = 4.0e-3
    yaw_saturation: float = math.radians(3.0)
    hover: float = 1.5e-3
    axial_saturation: float = 4.0e-3
    align_lateral: float = 0.3  # fraction of the chamfer
    align_yaw: float = math.radians(1.0)
    push: float = 0.35
    overshoot_probability: float = 0.35
    overshoot_gain: float = 3.0
    wiggle_force: float = 0.06
    wiggle_torque: float = 0.06
    wiggle_hz: float = 1.5
    jam_force: float = 0.6
    jam_steps: int = 10
    jam_progress: float = 0.1e-3
    backoff_steps: int = 8
    contact_yaw: str = "hold"
    """In contact: ``hold`` keeps servoing the yaw to the perceived pose (human-like-1); ``release``
    leaves the twist axis of the puck at rest (only the wiggle), so that the compliant wrist lets the
    chamfer turn the plug (human-like-3, issue 13)."""

    def __post_init__(self) -> None:
        if self.contact_yaw not in ("hold", "release"):
            raise ValueError(f"HumanLikeExpertV1Config.contact_yaw = {self.contact_yaw!r}: must be hold or release")
        if not 0 < self.smoothing <= 1:
            raise ValueError(f"HumanLikeExpertV1Config.smoothing = {self.smoothing}: must be in (0, 1]")
        if not 0 < self.max_deflection <= 1:
            raise ValueError(f"HumanLikeExpertV1Config.max_deflection = {self.max_deflection}: must be in (0, 1]")
        if self.lag_steps < 0:
            raise ValueError(f"HumanLikeExpertV1Config.lag_steps = {self.lag_steps}: must be >= 0")


# Its __init__, reset and overshoot rule are repeated by demos/expert.py's HumanLikeExpert, and its
# align / insert / back-off steps by sim/scripted.py's ExpertController, on purpose: all three make
# committed datasets, so none is rewritten to call another (see the config's note above).
class HumanLikeExpertV1:
    """Controller protocol: ``reset()`` and ``select_action(obs, info)``; reads ``info["privileged"]``."""

    def __init__(self, spec: ConnectorSpec, config: HumanLikeExpertV1Config | None = None, seed: int = 0,
                 control_hz: float = 20.0):
        self.spec = spec
        self.config = config or HumanLikeExpertV1Config()
        self.dt = 1.0 / control_hz
        self._seed = seed
        self._episode = 0
        self.reset()

    def reset(self) -> None:
        c = self.config
        self.rng = np.random.default_rng([self._seed, self._episode])
        self._episode += 1
        self._bias = np.array([*self.rng.normal(0, c.bias_lateral, 2), 0.0, self.rng.normal(0, c.bias_yaw)])
        self._seen: deque[np.ndarray] = deque(maxlen=c.lag_steps + 1)
        self._output = np.zeros(6, dtype=np.float32)
        self._t = 0
        self._phase0 = self.rng.uniform(0, 2 * math.pi)
        self._overshooting = self.rng.random() < c.overshoot_probability
        self._first_sign: np.ndarray | None = None
        self._inserting = False
        self._backoff = 0
        self._best_depth = -np.inf
        self._stalled = 0
        self.jams = 0

    def _perceive(self, true_pose: np.ndarray) -> np.ndarray:
        c = self.config
        jitter = np.array([*self.rng.normal(0, c.jitter_lateral, 2), 0.0, self.rng.normal(0, c.jitter_yaw)])
        self._seen.append(np.asarray(true_pose, dtype=float) + self._bias + jitter)
        return self._seen[0]  # the oldest: what the person saw lag_steps ago

    def select_action(self, obs: dict, info: dict) -> np.ndarray:
        c = self.config
        self._t += 1
        true_pose = np.asarray(info["privileged"]["relative_pose"], dtype=float)
        dx, dy, dz, dyaw = self._perceive(true_pose)
        depth = -true_pose[2]  # depth is felt (the plug stops), not seen: no lag on it
        gain = 1.0
        if self._overshooting:
            sign = np.sign([dx, dy])
            if self._first_sign is None:
                self._first_sign = sign
            elif np.any(sign != self._first_sign):
                self._overshooting = False  # crossed over: from here on, careful again
            gain = c.overshoot_gain
        fx = -gain * float(np.clip(dx / c.lateral_saturation, -1, 1))
        fy = -gain * float(np.clip(dy / c.lateral_saturation, -1, 1))
        yaw_t = -float(np.clip(dyaw / c.yaw_saturation, -1, 1))
        aligned = math.hypot(dx, dy) < c.align_lateral * self.spec.socket.chamfer and abs(dyaw) < c.align_yaw
        if depth > 0.5 * self.spec.socket.chamfer:
            aligned = True

        if self._backoff > 0:
            self._backoff -= 1
            push = -0.5
            if self._backoff == 0:
                self._inserting = False
        elif aligned or self._inserting:
            self._inserting = True
            push = c.push
            resisting = -float(obs["wrench"][2]) > c.jam_force * c.push * 10.0  # N: the push is 10 N per unit
            if depth > self._best_depth + c.jam_progress:
                self._best_depth, self._stalled = depth, 0
            elif resisting:
                self._stalled += 1
            if self._stalled >= c.jam_steps:
                self._backoff, self._stalled, self._best_depth = c.backoff_steps, 0, -np.inf
                self.jams += 1
            fx, fy = 0.5 * fx, 0.5 * fy
            if c.contact_yaw == "release":
                yaw_t = 0.0
        else:
            push = float(np.clip((dz - c.hover) / c.axial_saturation, -1, 1))

        self._output = puck_output(c, self._t, self.dt, self._phase0, (fx, fy, push, yaw_t), dyaw, self._output)
        return self._output.astype(np.float32)


def puck_output(c, step: int, dt: float, phase0: float, command: tuple[float, float, float, float], plug_yaw: float,
                previous: np.ndarray) -> np.ndarray:
    """What the SpaceMouse sends, shared by both demonstrators: the person's intended
    ``(fx, fy, push, yaw torque)`` in the socket frame with the wiggle overlaid, turned into the tool
    frame, saturated at ``max_deflection`` and smoothed by the hand (first-order, ``smoothing``)."""
    fx, fy, push, yaw_t = command
    phase = 2 * math.pi * c.wiggle_hz * step * dt + phase0
    fx += c.wiggle_force * math.sin(phase)
    yaw_t += c.wiggle_torque * math.sin(phase + math.pi / 2)
    raw = socket_to_tool_action((fx, fy), push, yaw_t, plug_yaw)
    raw = np.clip(raw, -c.max_deflection, c.max_deflection)
    return (1 - c.smoothing) * previous + c.smoothing * raw


def make_expert(env, seed: int = 0, config: HumanLikeExpertV1Config | None = None) -> HumanLikeExpertV1:
    """The demonstrator for ``collect --teleop expert``: ``env`` may be wrapped; its spec is used."""
    return HumanLikeExpertV1(env.unwrapped.spec_connector, config=config, seed=seed)


def make_releasing_expert(env, seed: int = 0) -> HumanLikeExpertV1:
    """``human-like-3``: human-like-1 that lets go of the twist in contact (``contact_yaw = release``)."""
    return make_expert(env, seed=seed, config=HumanLikeExpertV1Config(contact_yaw="release"))
