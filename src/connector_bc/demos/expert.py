"""Demonstrator ``human-like-2``: a human-like scripted demonstrator, the sim's stand-in for a
person with a SpaceMouse (issue 13; not the default, see demos/demonstrators.py).

The paper's operator takes about 120 steps (6 s) per insertion, up to 250 when the plug jams,
corrects jams and overlays a sinusoidal wiggle. The privileged expert of ``sim.scripted`` takes
about 35. This one drives from what a person sees, late and a little wrong, and behaves as a
person at the puck does:

| behaviour | parameter | default |
|---|---|---|
| reaction lag: acts on the pose it saw a while ago | ``lag_steps`` | 3 steps (150 ms) |
| perception error: a per-episode bias and per-step jitter | ``bias_lateral``, ``jitter_lateral`` | 0.08 mm, 0.05 mm (σ) |
| yaw judged from how far the plug's corners are off, so its error follows from the lateral one and the plug's half-width (``bias_yaw``/``jitter_yaw`` when off) | ``yaw_from_corners`` | on: σ_yaw = atan(σ_lateral / (W/2)), a 1.1° bias on D's 8 mm plug, 0.23° on the 40 mm car door; the first version had 0.25° on every plug, a corner offset 5× finer than its lateral perception on D |
| saturated deflection: rarely pushes the puck to its stop | ``max_deflection`` | 0.45 of full scale (4.5 N, 0.45 N·m) |
| smoothed deflection: hand + puck dynamics, a first-order lag | ``smoothing`` | 0.3 per step |
| a gain a person can hold with that lag (crossover model, below) | ``lateral_saturation``, ``yaw_saturation``, ``axial_saturation`` | 8 mm, 6°, 8 mm of error for full deflection |
| anticipation: leads the motion they see | ``lead_s`` | 0.15 s |
| overshoot now and then, then recovers | ``overshoot_probability``, ``overshoot_gain`` | 0.35 of episodes, ×2 gain until the first crossing |
| waits until the plug is over the mouth and still before pushing | ``align_lateral``, ``align_yaw``, ``settle_steps``, ``settle_speed`` | 0.3 of the chamfer, 1°, 3 steps under 1.5 mm/s |
| stops pushing and re-aligns when the plug slides off the mouth | ``abort_lateral`` | 1.0 of the chamfer |
| wiggle: a sinusoid overlaid on the output | ``wiggle_force``, ``wiggle_torque``, ``wiggle_hz`` | 0.06, 0.06, 1.5 Hz |
| sees the push stall (no wrench: a SpaceMouse has no force feedback) | ``jam_steps``, ``jam_progress`` | < 0.1 mm of progress for 10 steps of pushing |
| then twists it back and forth, wider each time, pushing lightly, while it looks again | ``twist_steps``, ``twist_torque``, ``twist_period_steps``, ``twist_push`` | up to 40 steps, 0.15 → 0.3 N·m, a 16-step period, 2.5 N |
| if the twist does not drop it in: backs off, re-aligns, with memory of the jams | ``backoff_steps``, ``refocus``, ``search_step`` | up to 8 steps back, to the hover height; the perception bias shrinks ×0.5 per jam; from the 2nd jam on the aim steps around the believed centre by 0.5 of the clearance per jam |

**Why these gains.** The plant is an integrator (the force controller turns a target force into a
speed: 20 mm/s at full scale), seen through 150 ms of lag and the 0.14 s smoothing of the hand.
McRuer's crossover model says a person sets their gain so that such a loop crosses over with a
comfortable phase margin. By a linear estimate (an integrator behind a 150 ms delay and a 0.14 s
first-order lag, saturation ignored; not a measurement), at 4 mm for full deflection (the first
version of this demonstrator) the loop crosses at about 5 rad/s with a 12° margin: on the small housings the plug swung through
the target about 10 times per demo before it entered (issue 13's diagnosis), and the demos
taught BC to push while swinging. At 8 mm with a 0.15 s lead it crosses at about 2.5 rad/s with a
margin above 50°: one overshoot at most, then it settles.

Its randomness comes from its own seeded generator, so a demo is reproducible from
(start pose, env seed, expert seed).
"""

from __future__ import annotations

import math
from collections import deque
from dataclasses import dataclass

import numpy as np

from connector_bc.connectors import ConnectorSpec
from connector_bc.demos.expert_v1 import puck_output

NAME = "human-like-2"
"""Its name in the registry (demos/demonstrators.py), part of every study dataset's key."""


# Fields, checks, __init__, reset and the overshoot rule repeat demos/expert_v1.py's (human-like-1),
# which this one began as a copy of. They stay apart on purpose: human-like-1 is frozen, its datasets
# and the cells trained on them are committed, so this one must be free to change without touching
# it; only puck_output (the SpaceMouse step), whose arithmetic both keep identical, is shared.
@dataclass
class HumanLikeExpertConfig:
    lag_steps: int = 3
    bias_lateral: float = 0.08e-3
    jitter_lateral: float = 0.05e-3
    yaw_from_corners: bool = True
    bias_yaw: float = math.radians(0.25)
    """Used only without ``yaw_from_corners``."""
    jitter_yaw: float = math.radians(0.1)
    """Used only without ``yaw_from_corners``."""
    max_deflection: float = 0.45
    smoothing: float = 0.3
    lateral_saturation: float = 8.0e-3
    yaw_saturation: float = math.radians(6.0)
    axial_saturation: float = 8.0e-3
    lead_s: float = 0.15
    hover: float = 1.5e-3
    align_lateral: float = 0.3  # fraction of the chamfer
    align_yaw: float = math.radians(1.0)
    settle_steps: int = 3
    settle_speed: float = 1.5e-3  # m/s of perceived lateral speed
    abort_lateral: float = 1.0  # fraction of the chamfer
    push: float = 0.35
    overshoot_probability: float = 0.35
    overshoot_gain: float = 2.0
    wiggle_force: float = 0.06
    wiggle_torque: float = 0.06
    wiggle_hz: float = 1.5
    jam_steps: int = 10
    jam_progress: float = 0.1e-3
    twist_steps: int = 40
    twist_torque: float = 0.15
    twist_period_steps: int = 16
    twist_push: float = 0.25
    backoff_steps: int = 8
    refocus: float = 0.5
    search_step: float = 0.5  # fraction of the clearance
    tremor: float = 0.0
    """Amplitude of the hand's tremor on the lateral deflection (0: none; the ``hardware`` profile's
    operator sets it)."""
    tremor_hz: float = 7.0

    def __post_init__(self) -> None:
        if not 0 < self.smoothing <= 1:
            raise ValueError(f"HumanLikeExpertConfig.smoothing = {self.smoothing}: must be in (0, 1]")
        if not 0 < self.max_deflection <= 1:
            raise ValueError(f"HumanLikeExpertConfig.max_deflection = {self.max_deflection}: must be in (0, 1]")
        if self.lag_steps < 0:
            raise ValueError(f"HumanLikeExpertConfig.lag_steps = {self.lag_steps}: must be >= 0")
        if self.lead_s < 0:
            raise ValueError(f"HumanLikeExpertConfig.lead_s = {self.lead_s}: must be >= 0")
        if not 0 < self.refocus <= 1:
            raise ValueError(f"HumanLikeExpertConfig.refocus = {self.refocus}: must be in (0, 1]")
        if self.settle_steps < 1:
            raise ValueError(f"HumanLikeExpertConfig.settle_steps = {self.settle_steps}: must be >= 1")


APPROACH, PUSH, TWIST, BACKOFF = "approach", "push", "twist", "backoff"


# Repeats parts of demos/expert_v1.py's HumanLikeExpertV1 on purpose (see the config's note above).
class HumanLikeExpert:
    """Controller protocol: ``reset()`` and ``select_action(obs, info)``; reads ``info["privileged"]``.

    ``phase`` (approach, push, twist, backoff), ``twists`` and ``jams`` (twists that did not drop it
    in) are public, for tests and analysis.
    """

    def __init__(self, spec: ConnectorSpec, config: HumanLikeExpertConfig | None = None, seed: int = 0,
                 control_hz: float = 20.0):
        self.spec = spec
        self.config = config or HumanLikeExpertConfig()
        self.dt = 1.0 / control_hz
        self._seed = seed
        self._episode = 0
        self.reset()

    def reset(self) -> None:
        c = self.config
        self.rng = np.random.default_rng([self._seed, self._episode])
        self._episode += 1
        self._bias_scale = 1.0
        self._draw_bias()
        self._seen: deque[np.ndarray] = deque(maxlen=c.lag_steps + 2)
        self._velocity = np.zeros(4)
        self._output = np.zeros(6, dtype=np.float32)
        self._t = 0
        self._phase0 = self.rng.uniform(0, 2 * math.pi)
        self._overshooting = self.rng.random() < c.overshoot_probability
        self._first_sign: np.ndarray | None = None
        self.phase = APPROACH
        self._settled = 0
        self._backoff = 0
        self._twist = 0
        self._twist_sign = 1.0
        self._best_depth = -np.inf
        self._stalled = 0
        self._aim_offset = np.zeros(2)  # lateral offset of the aim point from the believed centre (search)
        self.jams = 0
        self.twists = 0
        if c.tremor > 0:  # drawn only with a tremor, so that without one the demos stay as they were
            self._tremor_phase = self.rng.uniform(0, 2 * math.pi, 2)

    def _yaw_sigmas(self) -> tuple[float, float]:
        """(bias, jitter) of the perceived yaw, rad."""
        c = self.config
        if not c.yaw_from_corners:
            return c.bias_yaw, c.jitter_yaw
        half = self.spec.plug.width / 2  # a corner moves half the width times the yaw
        return math.atan(c.bias_lateral / half), math.atan(c.jitter_lateral / half)

    def _draw_bias(self) -> None:
        c, s = self.config, self._bias_scale
        yaw_bias = self._yaw_sigmas()[0]
        self._bias = np.array([*self.rng.normal(0, s * c.bias_lateral, 2), 0.0, self.rng.normal(0, s * yaw_bias)])

    def _perceive(self, true_pose: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(pose, velocity) as the person saw them ``lag_steps`` ago."""
        c = self.config
        jitter = np.array([*self.rng.normal(0, c.jitter_lateral, 2), 0.0, self.rng.normal(0, self._yaw_sigmas()[1])])
        self._seen.append(np.asarray(true_pose, dtype=float) + self._bias + jitter)
        i = max(0, len(self._seen) - 1 - c.lag_steps)  # the frame of lag_steps ago
        if i >= 1:
            # a person judges motion over a few frames, not from one jittery difference
            raw = (self._seen[i] - self._seen[i - 1]) / self.dt
            self._velocity = 0.5 * self._velocity + 0.5 * raw
        return self._seen[i], self._velocity

    def _after_jam(self) -> None:
        """A person who jammed looks again, more carefully, and from the second jam on aims a
        little beside where they believed the centre was."""
        c = self.config
        self.jams += 1
        self._bias_scale *= c.refocus
        self._draw_bias()
        if self.jams >= 2:
            angle = self.rng.uniform(0, 2 * math.pi)
            radius = c.search_step * self.spec.socket.clearance * (self.jams - 1)
            self._aim_offset = radius * np.array([math.cos(angle), math.sin(angle)])

    def _aim(self, seen: np.ndarray, velocity: np.ndarray, gain: float) -> tuple[float, float, float, float]:
        """(fx, fy, approach push, yaw torque) toward what the person sees, before the phase's rules."""
        c = self.config
        dx, dy = seen[0] - self._aim_offset[0], seen[1] - self._aim_offset[1]
        lead = c.lead_s
        fx = -gain * float(np.clip((dx + lead * velocity[0]) / c.lateral_saturation, -1, 1))
        fy = -gain * float(np.clip((dy + lead * velocity[1]) / c.lateral_saturation, -1, 1))
        yaw_t = -float(np.clip((seen[3] + lead * velocity[3]) / c.yaw_saturation, -1, 1))
        push = float(np.clip((seen[2] - c.hover + lead * velocity[2]) / c.axial_saturation, -1, 1))
        return fx, fy, push, yaw_t

    def _phase_command(self, fx: float, fy: float, approach_push: float, yaw_t: float) -> tuple[float, float, float, float]:
        """The phase's rules (set by :meth:`_update_phase`) applied to the aimed command."""
        c = self.config
        if self._pushed:  # pressing on a wall only adds friction (twice on the step a push turns into a twist)
            fx, fy = 0.5 * fx, 0.5 * fy
        if self.phase == TWIST:
            grow = 1.0 + self._twist / max(c.twist_steps, 1)  # wider each swing
            swing = math.sin(2 * math.pi * self._twist / c.twist_period_steps)
            return 0.5 * fx, 0.5 * fy, c.twist_push, self._twist_sign * c.twist_torque * grow * (0.5 + swing)
        if self.phase == PUSH:
            return fx, fy, c.push, yaw_t
        if self.phase == BACKOFF:
            return fx, fy, -0.5, yaw_t
        return fx, fy, approach_push, yaw_t

    def _overshoot_gain(self, seen: np.ndarray) -> float:
        c = self.config
        if not self._overshooting:
            return 1.0
        sign = np.sign([seen[0] - self._aim_offset[0], seen[1] - self._aim_offset[1]])
        if self._first_sign is None:
            self._first_sign = sign
        elif np.any(sign != self._first_sign):
            self._overshooting = False  # crossed over: from here on, careful again
        return c.overshoot_gain

    def _update_phase(self, seen: np.ndarray, velocity: np.ndarray, depth: float) -> None:
        """Approach, push, twist, back off: the state machine, from what the person sees and feels."""
        c = self.config
        dx, dy = seen[0] - self._aim_offset[0], seen[1] - self._aim_offset[1]
        dz, dyaw = seen[2], seen[3]
        chamfer = self.spec.socket.chamfer
        lateral = math.hypot(dx, dy)
        in_mouth = depth > 0.5 * chamfer  # the walls guide it from here

        if self.phase == APPROACH:
            still = math.hypot(velocity[0], velocity[1]) < c.settle_speed
            aligned = lateral < c.align_lateral * chamfer and abs(dyaw) < c.align_yaw
            self._settled = self._settled + 1 if (aligned and still) or in_mouth else 0
            if self._settled >= c.settle_steps:
                self.phase, self._best_depth, self._stalled = PUSH, -np.inf, 0
        elif self.phase == PUSH and not in_mouth and lateral > c.abort_lateral * chamfer:
            self.phase, self._settled = APPROACH, 0  # it slid off the mouth: stop, re-align
        elif self.phase == TWIST:
            self._twist += 1
            if depth > self._best_depth + c.jam_progress:  # it dropped in: push it home
                self.phase, self._best_depth, self._stalled = PUSH, depth, 0
            elif self._twist >= c.twist_steps:  # no luck: lift, look again, re-align
                self.phase, self._backoff = BACKOFF, c.backoff_steps
                self._after_jam()
        elif self.phase == BACKOFF:
            self._backoff -= 1
            if self._backoff <= 0 or dz > c.hover:
                self.phase, self._settled = APPROACH, 0

        self._pushed = self.phase == PUSH
        if self.phase == PUSH:
            # A SpaceMouse gives no force feedback: the person sees the plug stop, nothing more.
            if depth > self._best_depth + c.jam_progress:
                self._best_depth, self._stalled = depth, 0
            else:
                self._stalled += 1
            if self._stalled >= c.jam_steps and not depth > 0.8 * self.spec.socket.depth:
                # it stopped: twist it, first the way the yaw looks off (memory: the other way next time)
                self.phase, self._twist = TWIST, 0
                self.twists += 1
                self._twist_sign = -float(np.sign(dyaw) or 1.0) * (1.0 if self.jams % 2 == 0 else -1.0)

    def _with_tremor(self, output: np.ndarray) -> np.ndarray:
        c = self.config
        if c.tremor <= 0:
            return output.astype(np.float32)
        tremor = c.tremor * np.sin(2 * math.pi * c.tremor_hz * self._t * self.dt + self._tremor_phase)
        # on the hand, not in the smoothed state: the next step starts from the intended deflection
        return np.concatenate([np.clip(output[:2] + tremor, -1, 1), output[2:]]).astype(np.float32)

    def select_action(self, obs: dict, info: dict) -> np.ndarray:
        self._t += 1
        true_pose = np.asarray(info["privileged"]["relative_pose"], dtype=float)
        seen, velocity = self._perceive(true_pose)
        depth = -true_pose[2]  # depth is felt (the plug stops), not seen: no lag on it
        gain = self._overshoot_gain(seen)
        aimed = self._aim(seen, velocity, gain)
        self._update_phase(seen, velocity, depth)
        command = self._phase_command(*aimed)
        self._output = puck_output(self.config, self._t, self.dt, self._phase0, command, seen[3], self._output)
        return self._with_tremor(self._output)


class CleanLabelExpert(HumanLikeExpert):
    """``human-like-2-clean-labels``: human-like-2 that executes exactly what human-like-2 does, while
    the store keeps its action before the per-step jitter and the tremor (``recorded_action``, read
    by demos/recorder.py, as DART's labels are): the same commands computed from the pose it
    perceives without this step's jitter (lag and per-episode bias kept), through its own copy of
    the hand's smoothing, and no tremor. It measures what the noise in the labels costs (issue 36).
    The phase (push, twist, back off) follows the executed, jittered perception: the label differs
    only in the aim, as a person's intent would."""

    def reset(self) -> None:
        super().reset()
        self._seen_clean: deque[np.ndarray] = deque(maxlen=self.config.lag_steps + 2)
        self._velocity_clean = np.zeros(4)
        self._label_output = np.zeros(6, dtype=np.float32)
        self.recorded_action: np.ndarray | None = None

    def _perceive(self, true_pose: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        seen, velocity = super()._perceive(true_pose)  # draws the jitter, as human-like-2 does
        self._seen_clean.append(np.asarray(true_pose, dtype=float) + self._bias)
        i = max(0, len(self._seen_clean) - 1 - self.config.lag_steps)
        if i >= 1:
            raw = (self._seen_clean[i] - self._seen_clean[i - 1]) / self.dt
            self._velocity_clean = 0.5 * self._velocity_clean + 0.5 * raw
        self._clean = self._seen_clean[i]
        return seen, velocity

    def select_action(self, obs: dict, info: dict) -> np.ndarray:
        self._t += 1
        true_pose = np.asarray(info["privileged"]["relative_pose"], dtype=float)
        seen, velocity = self._perceive(true_pose)
        depth = -true_pose[2]
        gain = self._overshoot_gain(seen)
        aimed = self._aim(seen, velocity, gain)
        aimed_clean = self._aim(self._clean, self._velocity_clean, gain)
        self._update_phase(seen, velocity, depth)
        c = self.config
        self._output = puck_output(c, self._t, self.dt, self._phase0, self._phase_command(*aimed), seen[3], self._output)
        self._label_output = puck_output(c, self._t, self.dt, self._phase0, self._phase_command(*aimed_clean),
                                         self._clean[3], self._label_output)
        self.recorded_action = np.clip(self._label_output, -1, 1).astype(np.float32)
        return self._with_tremor(self._output)


ALIGN_HEIGHT = 3.0e-3
"""``human-like-2-descend-first`` aligns only below this height above the mouth, m (issue 37)."""


class DescendFirstExpert(HumanLikeExpert):
    """``human-like-2-descend-first``: human-like-2 that first brings the plug straight down to
    :data:`ALIGN_HEIGHT` above the socket and only then aligns it, as a person who looks closely
    only once the plug is near does.

    Why (issue 37): the policy's one camera looks down at 45°, so the plug's offset towards it (dy)
    and its height move the image along one axis. A pose head trained on hindsight labels reads dy
    to 0.5-0.7 mm below 3 mm and to 2.5-3.7 mm above (scripts/pose_head_probe.py, car door). human-
    like-2 aligns from the start, where the policy cannot see what it corrects, and arrives aligned,
    so its demos never show a correction near the face, where the policy could see one. This one
    makes every lateral correction where the camera resolves it. Below the height, and in every
    later phase, it is human-like-2."""

    def _aim(self, seen: np.ndarray, velocity: np.ndarray, gain: float) -> tuple[float, float, float, float]:
        fx, fy, push, yaw_t = super()._aim(seen, velocity, gain)
        if self.phase == APPROACH and seen[2] > ALIGN_HEIGHT:
            return 0.0, 0.0, push, 0.0  # down first: no lateral or yaw command above the height
        return fx, fy, push, yaw_t


def make_descend_first_expert(env, seed: int = 0) -> DescendFirstExpert:
    """``human-like-2-descend-first`` (:class:`DescendFirstExpert`), with the profile's operator."""
    realism = getattr(env.unwrapped, "realism", None)
    config = operator_config(realism.operator) if realism is not None and realism.operator.enabled else None
    return DescendFirstExpert(env.unwrapped.spec_connector, config=config, seed=seed)


def operator_config(operator, base: HumanLikeExpertConfig | None = None) -> HumanLikeExpertConfig:
    """``base`` with the perception, lag and tremor of a realism profile's ``operator`` factor
    (``sim/realism.py``, which has the sources). Yaw is then judged directly (1-2°), not from the
    corners: through a webcam the corners are a pixel wide."""
    import dataclasses

    return dataclasses.replace(
        base or HumanLikeExpertConfig(), bias_lateral=operator.bias_lateral, jitter_lateral=operator.jitter_lateral,
        yaw_from_corners=False, bias_yaw=operator.bias_yaw, jitter_yaw=operator.jitter_yaw,
        lag_steps=operator.lag_steps, tremor=operator.tremor, tremor_hz=operator.tremor_hz)


def make_expert(env, seed: int = 0, config: HumanLikeExpertConfig | None = None) -> HumanLikeExpert:
    """The demonstrator for ``collect --teleop expert``: ``env`` may be wrapped; its spec is used,
    and its realism profile's operator factor, when that is on."""
    realism = getattr(env.unwrapped, "realism", None)
    if realism is not None and realism.operator.enabled:
        config = operator_config(realism.operator, config)
    return HumanLikeExpert(env.unwrapped.spec_connector, config=config, seed=seed)


COARSE_SIGHT = {"bias_lateral": 1.0e-3, "jitter_lateral": 0.2e-3, "bias_yaw": math.radians(2.0),
                "jitter_yaw": math.radians(0.4)}
"""``human-like-2-coarse-sight``: a person judging a small housing from about a metre away.

| value | here | frozen ``hardware`` | reading of the sources |
|---|---|---|---|
| ``bias_lateral`` σ | 1.0 mm | 0.15 mm | acuity (1 arcmin) resolves 0.29 mm at 1 m, but the mouth is under the plug, seen obliquely and foreshortened: a person aligns a hidden feature to about a millimetre, the top of the profile's own free range (0.15-1.0 mm, sim/realism.py: "through a webcam ~1 mm") |
| ``jitter_lateral`` σ | 0.2 mm | 0.03 mm | a fifth of the bias, as the profile's |
| ``bias_yaw`` σ | 2.0° | 1.0° | the top of the profile's "about 1-2°" |
| ``jitter_yaw`` σ | 0.4° | 0.2° | a fifth of the bias |

Lag and tremor stay the profile's. It keeps human-like-2's search in contact (twist, back off,
look again, step around the believed centre), so most of its demos search by feel, as the
paper's operator had to (issue 36).
"""


def make_coarse_sight_expert(env, seed: int = 0) -> HumanLikeExpert:
    """``human-like-2-coarse-sight`` (:data:`COARSE_SIGHT`)."""
    import dataclasses

    realism = getattr(env.unwrapped, "realism", None)
    base = HumanLikeExpertConfig()
    if realism is not None and realism.operator.enabled:
        base = operator_config(realism.operator)
    config = dataclasses.replace(base, yaw_from_corners=False, **COARSE_SIGHT)
    return HumanLikeExpert(env.unwrapped.spec_connector, config=config, seed=seed)


def make_clean_label_expert(env, seed: int = 0) -> CleanLabelExpert:
    """``human-like-2-clean-labels`` (:class:`CleanLabelExpert`): human-like-2's demos, labels
    without the per-step jitter and the tremor."""
    realism = getattr(env.unwrapped, "realism", None)
    config = operator_config(realism.operator) if realism is not None and realism.operator.enabled else None
    return CleanLabelExpert(env.unwrapped.spec_connector, config=config, seed=seed)
