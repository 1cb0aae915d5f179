"""Realism profiles: how close the twin comes to the paper's UR5e cell (issue 14).

A profile is a named, typed config of five factors, each applied in the layer where it lives
physically:

| factor | where | what |
|---|---|---|
| ``ft`` | ``sim/ft_sensor.py`` (the observation only) | UR5e-class noise, slow bias drift, hysteresis after a push, tare error at reset |
| ``camera`` | ``sim/webcam.py`` + ``sim/scene.py`` | a webcam at 0.5-0.6 m rendered at VGA, centre-cropped and resized; shot + read noise, exposure and gain per episode, flicker, frame latency |
| ``controller`` | ``sim/env.py`` step loop | force-mode tracking error per episode and axis, stiction (a dead band on the force error) |
| ``parts`` | ``sim/env.py`` reset | friction and clearance drawn per episode; the car-door socket placed with an error nothing observes |
| ``operator`` | ``demos/expert.py`` (``human-like-2``) | a person's perception (webcam and eye), reaction lag and tremor; the demonstrator never reads the wrench |

``ideal`` is the twin as it was before this module: every factor off. ``hardware`` turns all five
on, with the values of the tables below. ``hardware-2`` (issue 37) is ``hardware`` with a person's
coarse sight in the operator factor and a demonstrator who searches by sliding
(:data:`HARDWARE_2_OPERATOR`); ``hardware`` stays frozen, with its cells and their keys. Select one with ``--realism NAME`` on every command;
switch one factor alone with ``--realism.FACTOR on|off`` (e.g. ``--realism hardware
--realism.camera off``), which the CLI turns into the spec string ``hardware:camera=off``.

The profile (its canonical spec string and its full values) is recorded in every dataset and every
run, and is part of every study cell's key, so that no ``ideal`` store is ever reused for
``hardware``.

**Free values.** Where a source gives a range, the value below is the one chosen inside it, and
the range is in the table. Calibration (issue 14, Fig. 3 and Fig. 4 of the paper) may move a free
value only inside its range; docs/results/realism/ records what it chose.

**Frozen** (issue 14, calibration round 2). The first values (F/T σ 1.2 N, webcam at 0.55 m,
operator bias 0.5 mm and 1.5°) gave k = 10 16.7 % on the car door (paper 96.7 %). Every free value
that makes the task harder was then moved to the least noisy end of its range (bold in the tables);
k = 10 rose to 43.3 %, still far below the paper, and the calibration stopped at the edge of the
range, as the issue asks. Changing a value here changes every ``hardware`` cell's key
(experiments/cells.py keys a profile by its values), so no cell of other values is reused.
"""

from __future__ import annotations

import dataclasses
import hashlib
import json
import math
import re
from dataclasses import dataclass, field
from typing import Any

FACTORS = ("ft", "camera", "controller", "parts", "operator")


def _check_ranges(factor: str, values: Any, rules: dict[str, str]) -> None:
    """Refuse a value outside its valid range, in one line that names the field and the range: a
    negative σ, a camera behind the scene or a 700 % spread would otherwise run without a word.
    ``rules`` maps a field to ``">= 0 N"``, ``"> 0 m"`` or ``"in [0, 1]"`` (an interval, open at a
    round bracket), which is both the check and the message; NaN and infinities fail every rule."""
    for name, rule in rules.items():
        value = getattr(values, name)
        if isinstance(value, bool) or not isinstance(value, (int, float)):
            raise ValueError(f"realism {factor}.{name} = {value!r}: must be a number {rule}")
        if rule.startswith("in "):
            opening, low, high, closing = re.match(r"in ([\[(])(\S+), (\S+?)([\])])", rule).groups()
            ok = (value >= float(low) if opening == "[" else value > float(low)) and \
                 (value <= float(high) if closing == "]" else value < float(high))
        else:
            op, bound = rule.split(" ")[:2]
            ok = value >= float(bound) if op == ">=" else value > float(bound)
        if not (ok and math.isfinite(value)):
            raise ValueError(f"realism {factor}.{name} = {_fmt(value)}: must be {rule}")


@dataclass(frozen=True)
class FTFactor:
    """The UR5e's built-in F/T sensor, as the policy reads it at 20 Hz.

    | value | default | source |
    |---|---|---|
    | ``noise_force`` σ | **0.9 N** (free: 0.9-1.75; calibrated) | UR5e datasheet: force precision 3.5 N (2nd-hand quote); read as a ±2σ-±3σ band |
    | ``noise_torque`` σ | **0.05 N·m** (free: 0.05-0.1; calibrated) | datasheet: torque precision 0.2 N·m, the same reading |
    | ``drift_force`` | 0.013 N/s σ per axis | a user saw Fz drift 0.07 -> 4.09 N in ~5 min at rest (Universal_Robots_ROS_Driver issue 633) |
    | ``drift_torque`` | 0.0007 N·m/s | the force drift scaled by the torque/force precision ratio (no torque figure) |
    | ``hysteresis`` | 0.03 of the episode's peak, per axis | after an 80 N push the reading does not return to zero (driver issue 670); no magnitude given, chosen |
    | ``tare_force``, ``tare_torque`` σ | 0.9 N, 0.05 N·m (follow the noise) | tare from one reading: its error is one noise sample; accuracy 4.0 N / 0.3 N·m bounds it |

    The controller's own 500 Hz loop keeps the ideal sensor: only the observation changes.
    """

    enabled: bool = False
    noise_force: float = 0.9
    noise_torque: float = 0.05
    drift_force: float = 0.013
    drift_torque: float = 0.0007
    hysteresis: float = 0.03
    tare_force: float = 0.9
    tare_torque: float = 0.05

    def __post_init__(self) -> None:
        _check_ranges("ft", self, {
            "noise_force": ">= 0 N", "noise_torque": ">= 0 N·m", "drift_force": ">= 0 N/s",
            "drift_torque": ">= 0 N·m/s", "hysteresis": "in [0, 1] (of the episode's peak)",
            "tare_force": ">= 0 N", "tare_torque": ">= 0 N·m"})


OFFSCREEN_SIDE = 2048
"""The scene's offscreen buffer (sim/scene.py): the largest side a render may have."""


def supersampled_side(supersample: int, image_size: int) -> int:
    """The side of a square render at ``supersample`` x ``image_size``, within the offscreen buffer
    (the webcam's ``supersample`` render and the ideal camera's, sim/webcam.py)."""
    return min(supersample * image_size, OFFSCREEN_SIDE)


@dataclass(frozen=True)
class CameraFactor:
    """A Logitech VGA-class webcam (the paper's), fixed at the socket.

    | value | default | source |
    |---|---|---|
    | ``distance`` | **0.5 m** (free: 0.5-0.6; calibrated) | REALISM_NOTES: "0.5-0.6 m from the socket" (the issue's reading of the paper's cell) |
    | ``fovy`` | 28.6° | C270: 48.8 × 28.6° for 16:9 (2nd-hand); VGA keeps the sensor's height |
    | ``frame`` | 640 × 480 | VGA, the paper's webcam mode |
    | ``crop`` | auto: 480 × image_size / 224 px | the centre square a user cuts before resizing. The paper squares the full frame height (480 px, 0.53 mm per native px at 0.5 m) into 224 px: ~1.14 mm per px (1.25 at 0.55 m), inside the notes' 1.1-1.4. A smaller input (the ``cpu`` preset's 96 px) is a compute reduction, not a coarser camera: it cuts a proportionally smaller square (206 px at 96) and keeps the paper's mm per px. A number fixes the crop |
    | ``elevation`` | 45° | the ideal camera's, so only resolution and noise change |
    | ``read_noise`` σ | 2.0 DN | no public figure (REALISM_NOTES): a shot-plus-read model, chosen and stated |
    | ``shot_noise`` | 0.25 DN² per DN | variance of the shot noise per grey level, chosen and stated |
    | ``exposure_spread`` | ±15 % gain per episode | auto exposure and gain, chosen |
    | ``offset_spread`` | ±8 DN per episode | black level and ambient light, chosen |
    | ``flicker`` | 1 % σ per frame | small light changes, chosen |
    | ``latency_steps`` | 2 (100 ms at 20 Hz) | glass to frame 90-100 ms (REALISM_NOTES) |
    | ``render`` | ``supersample`` | how the frame is made, below; not a property of the camera |

    ``render = "vga"`` renders the full 640 × 480 frame, cuts the centre square and resizes it with
    OpenCV's area filter: the literal path, but MuJoCo's software renderer took 18.8 ms per VGA frame
    here, against 3.7 ms at 96 px and 6.2 ms at 192 px (one run, both cores shared with studies).
    ``"supersample"``
    (default) renders only the crop's field of view at ``supersample`` × the output size and
    area-resizes that: the same pinhole geometry, and edges that are anti-aliased as the webcam's
    optics and resize make them (a grey level between two pixels carries the sub-pixel position a
    policy can use; MuJoCo's ``offsamples`` stay 0 here), at a fraction of the cost. 2× gives each
    edge pixel 5 grey levels before the noise; ``supersample = 1`` is the fastest and aliased.
    ``benchmarks/sim_speed.py`` times them.
    """

    enabled: bool = False
    distance: float = 0.5
    fovy: float = 28.6
    frame_width: int = 640
    frame_height: int = 480
    crop: int | None = None
    paper_image_size: int = 224
    elevation: float = 45.0
    read_noise: float = 2.0
    shot_noise: float = 0.25
    exposure_spread: float = 0.15
    offset_spread: float = 8.0
    flicker: float = 0.01
    latency_steps: int = 2
    render: str = "supersample"
    supersample: int = 2

    def __post_init__(self) -> None:
        if self.render not in ("supersample", "vga"):
            raise ValueError(f"realism camera.render = {self.render!r}; known: supersample, vga")
        # elevation < 90°: the camera looks at the socket from the front (sim/scene.py's look-at
        # has no right axis straight down); > 0: from above the table
        _check_ranges("camera", self, {
            "distance": "> 0 m", "fovy": "in (0, 180) °", "frame_width": ">= 1 px", "frame_height": ">= 1 px",
            "paper_image_size": ">= 1 px", "elevation": "in (0, 90) °", "read_noise": ">= 0 DN",
            "shot_noise": ">= 0 DN² per DN", "exposure_spread": "in [0, 1] (of the gain)",
            "offset_spread": ">= 0 DN", "flicker": "in [0, 1] (of the gain)", "latency_steps": ">= 0 steps",
            "supersample": ">= 1"})
        if self.crop is not None and not 16 <= self.crop <= self.frame_height:
            raise ValueError(f"realism camera.crop = {self.crop}: must be in [16, {self.frame_height}] px "
                             "(camera.frame_height)")

    def crop_px(self, image_size: int) -> int:
        """The side of the centre square cut from the VGA frame, native px."""
        if self.crop is not None:
            return self.crop
        return min(self.frame_height, round(self.frame_height * image_size / self.paper_image_size))

    def crop_fovy(self, image_size: int) -> float:
        """The vertical field of view of the centre crop, degrees."""
        half = math.tan(math.radians(self.fovy) / 2) * self.crop_px(image_size) / self.frame_height
        return math.degrees(2 * math.atan(half))

    def render_shape(self, image_size: int) -> tuple[int, int]:
        """(height, width) that MuJoCo renders."""
        if self.render == "vga":
            return self.frame_height, self.frame_width
        side = supersampled_side(self.supersample, image_size)
        return side, side

    def render_fovy(self, image_size: int) -> float:
        return self.fovy if self.render == "vga" else self.crop_fovy(image_size)

    def mm_per_px(self, image_size: int) -> float:
        """Size of one output pixel at the socket, mm."""
        field_m = 2 * self.distance * math.tan(math.radians(self.fovy) / 2) * self.crop_px(image_size) / self.frame_height
        return field_m / image_size * 1e3


@dataclass(frozen=True)
class ControllerFactor:
    """UR5e force mode, which does not track its target exactly.

    | value | default | source |
    |---|---|---|
    | ``tracking_low``, ``tracking_high`` | 0.895-1.326 × the target, per episode and axis | a 10 N target gave 8.95-13.26 N across the workspace (Trochimczuk et al., Sensors 2026) |
    | ``stiction_force`` | 0.38 N dead band on the force error | ~0.38 N mean deviation over 1-10 N with tuned settings (same paper) |
    | ``stiction_torque`` | 0.02 N·m | the force dead band scaled by the torque/force action scale ratio (0.1 m); chosen |
    """

    enabled: bool = False
    tracking_low: float = 0.895
    tracking_high: float = 1.326
    stiction_force: float = 0.38
    stiction_torque: float = 0.02

    def __post_init__(self) -> None:
        _check_ranges("controller", self, {"tracking_low": "> 0 (× the target)", "stiction_force": ">= 0 N",
                                           "stiction_torque": ">= 0 N·m"})
        if not (self.tracking_high >= self.tracking_low and math.isfinite(self.tracking_high)):
            raise ValueError(f"realism controller.tracking_high = {_fmt(self.tracking_high)}: must be >= "
                             f"controller.tracking_low ({_fmt(self.tracking_low)})")


@dataclass(frozen=True)
class PartsFactor:
    """Part-to-part spread, and the car-door panel's placement.

    | value | default | source |
    |---|---|---|
    | ``friction_spread`` | ±20 % of the spec's friction, per episode | no figure for these housings; plastic-on-plastic friction varies by tens of percent, chosen |
    | ``clearance_spread`` | ±20 % of the spec's clearance, per episode | manufacturing spread, chosen (the cavity walls move, the plug stays) |
    | ``placement_lateral`` σ | 0.3 mm, car door only | IndustReal/Factory train with ~1 mm of socket-pose noise; a fixtured panel is placed better, chosen |
    | ``placement_yaw`` σ | 0.3°, car door only | chosen, as above |
    """

    enabled: bool = False
    friction_spread: float = 0.2
    clearance_spread: float = 0.2
    placement_lateral: float = 0.3e-3
    placement_yaw: float = math.radians(0.3)

    def __post_init__(self) -> None:
        # ± a fraction: above 1, sim/env.py would draw a negative friction
        _check_ranges("parts", self, {
            "friction_spread": "in [0, 1] (of the spec's friction)",
            "clearance_spread": "in [0, 1] (of the spec's clearance)",
            "placement_lateral": ">= 0 m", "placement_yaw": ">= 0 rad"})


@dataclass(frozen=True)
class OperatorFactor:
    """A person behind a SpaceMouse, watching the cell (``human-like-2`` takes these values).

    | value | default | source |
    |---|---|---|
    | ``bias_lateral`` σ per episode | **0.15 mm** (free: 0.15-1.0; calibrated) | eye acuity ~1 arcmin = 0.15 mm at 0.5 m; through a webcam ~1 mm (REALISM_NOTES) |
    | ``jitter_lateral`` σ per step | 0.03 mm | chosen, a fifth of the bias |
    | ``bias_yaw`` σ | **1.0°** (free: 1-2; calibrated) | the issue's "about 1-2°" |
    | ``jitter_yaw`` σ | 0.2° | chosen, a fifth of the bias |
    | ``lag_steps`` | 4 (200 ms) | simple visual reaction 190-250 ms |
    | ``tremor`` | 0.03 of full deflection at 7 Hz | physiological tremor peaks at 6-12 Hz (mode ~7 Hz), 40-50 µm of hand motion; the puck's travel is ~1-2 mm, so a few percent |

    A SpaceMouse has no force feedback: the demonstrator sees the plug stop, tilt or slide and
    reads no wrench (``human-like-2`` never does; ``human-like-1`` does and is refused here).
    """

    enabled: bool = False
    bias_lateral: float = 0.15e-3
    jitter_lateral: float = 0.03e-3
    # 1.0° and 0.2° written as the calibration round ran them (rad, 4 digits): a cell is keyed by
    # its values, and these are the values the frozen profile's cells were measured with.
    bias_yaw: float = 0.01745
    jitter_yaw: float = 0.0035
    lag_steps: int = 4
    tremor: float = 0.03
    tremor_hz: float = 7.0

    def __post_init__(self) -> None:
        _check_ranges("operator", self, {
            "bias_lateral": ">= 0 m", "jitter_lateral": ">= 0 m", "bias_yaw": ">= 0 rad", "jitter_yaw": ">= 0 rad",
            "lag_steps": ">= 0 steps", "tremor": "in [0, 1] (of full deflection)", "tremor_hz": ">= 0 Hz"})


@dataclass(frozen=True)
class RealismProfile:
    name: str = "ideal"
    ft: FTFactor = field(default_factory=FTFactor)
    camera: CameraFactor = field(default_factory=CameraFactor)
    controller: ControllerFactor = field(default_factory=ControllerFactor)
    parts: PartsFactor = field(default_factory=PartsFactor)
    operator: OperatorFactor = field(default_factory=OperatorFactor)

    def enabled(self) -> dict[str, bool]:
        return {f: getattr(self, f).enabled for f in FACTORS}

    def switched(self, **factors: bool) -> RealismProfile:
        """This profile with the named factors turned on or off (their values stay)."""
        changes = {}
        for name, on in factors.items():
            if name not in FACTORS:
                raise ValueError(f"realism factor {name!r}; known: {', '.join(FACTORS)}")
            changes[name] = dataclasses.replace(getattr(self, name), enabled=bool(on))
        return dataclasses.replace(self, **changes)

    def with_values(self, factor: str, **values: Any) -> RealismProfile:
        """This profile with some values of one factor changed (calibration, ablations)."""
        return dataclasses.replace(self, **{factor: dataclasses.replace(getattr(self, factor), **values)})

    @property
    def spec(self) -> str:
        """The canonical spec string: the base name, plus each factor switch and each value that
        differs from it (``hardware:camera=off,ft.noise_force=1.75``)."""
        base = PROFILES[self.name]
        diffs = [f"{f}={'on' if on else 'off'}" for f, on in self.enabled().items() if on != base.enabled()[f]]
        for f in FACTORS:
            mine, theirs = getattr(self, f), getattr(base, f)
            diffs += [f"{f}.{k.name}={_fmt(getattr(mine, k.name))}" for k in dataclasses.fields(mine)
                      if k.name != "enabled" and getattr(mine, k.name) != getattr(theirs, k.name)]
        return self.name + (":" + ",".join(diffs) if diffs else "")

    def to_dict(self) -> dict[str, Any]:
        return {"spec": self.spec, **dataclasses.asdict(self)}

    @property
    def values_id(self) -> str:
        """``name@hash`` of every value, not of the spelling: a study cell keyed by it is never
        reused once a profile's defaults change (a freeze, a recalibration), and two spellings of
        the same values (``hardware`` and its explicit values) share their cells."""
        text = json.dumps(dataclasses.asdict(self), sort_keys=True, default=str)
        return f"{self.name}@{hashlib.sha256(text.encode()).hexdigest()[:12]}"

    @classmethod
    def from_dict(cls, d: dict[str, Any]) -> RealismProfile:
        kinds = {"ft": FTFactor, "camera": CameraFactor, "controller": ControllerFactor, "parts": PartsFactor,
                 "operator": OperatorFactor}
        return cls(name=d["name"], **{f: kinds[f](**d[f]) for f in FACTORS})


def _hardware() -> RealismProfile:
    return RealismProfile(name="hardware", ft=FTFactor(enabled=True), camera=CameraFactor(enabled=True),
                          controller=ControllerFactor(enabled=True), parts=PartsFactor(enabled=True),
                          operator=OperatorFactor(enabled=True))


HARDWARE_2_OPERATOR = {"bias_lateral": 1.0e-3, "jitter_lateral": 0.2e-3, "bias_yaw": 0.03491, "jitter_yaw": 0.00698}
"""The ``operator`` values of ``hardware-2``, the only ones that differ from ``hardware`` (issue 37).

| value | ``hardware-2`` | ``hardware`` (frozen) | source or argument |
|---|---|---|---|
| ``bias_lateral`` σ | 1.0 mm | 0.15 mm | the top of the factor's own free range (0.15-1.0 mm, "through a webcam ~1 mm", REALISM_NOTES). Eye acuity (1 arcmin, 0.15 mm at 0.5 m) is for a high-contrast edge in plain view; the mouth the operator aligns to is under the plug, seen obliquely. The error budget (issue 36, docs/results/budget/) measured what the frozen 0.15 mm does: its demos follow a pose BC cannot see (a policy given the exact pose inserts 73 % of the car door against 32 %) |
| ``jitter_lateral`` σ | 0.2 mm | 0.03 mm | a fifth of the bias, as ``hardware``'s |
| ``bias_yaw`` σ | 2.0° | 1.0° | the top of the issue's "about 1-2°" |
| ``jitter_yaw`` σ | 0.4° | 0.2° | a fifth of the bias |

Lag (200 ms) and tremor stay ``hardware``'s, and so does every other factor. The operator's
behaviour differs too: ``hardware-2``'s default demonstrator is ``human-like-4``
(demos/scrubbing.py), who finds the mouth by sliding the plug over the socket's face, as a person
who cannot see it to a millimetre must; ``human-like-2`` with this sight inserted only 15 % of D
and 33 % of the car door itself (issue 36).
"""


def _hardware_2() -> RealismProfile:
    frozen = _hardware()
    return dataclasses.replace(frozen, name="hardware-2",
                               operator=dataclasses.replace(frozen.operator, **HARDWARE_2_OPERATOR))


PROFILES: dict[str, RealismProfile] = {"ideal": RealismProfile(), "hardware": _hardware(),
                                       "hardware-2": _hardware_2()}
"""The registry of realism profiles."""

DEFAULT_REALISM = "ideal"
"""The library's default (the env, ``evaluate_controller``): exact physics, for tests and debugging."""

COMMAND_REALISM = "hardware"
"""The default of the user's commands (``collect``, ``evaluate`` of a scripted policy, the
quickstart): the twin as the cell behaves (issue 14). ``--realism ideal`` brings back exact physics."""


def _fmt(value: Any) -> str:
    return f"{value:g}" if isinstance(value, float) else str(value)


def _parse_value(text: str, spec: str, item: str, current: Any) -> Any:
    """A value for a field whose current value is ``current`` (its type decides the parse)."""
    if text == "None":
        return None
    try:
        if isinstance(current, bool):
            return {"true": True, "false": False}[text.lower()]
        if isinstance(current, int) or (current is None and text.isdigit()):
            return int(text)
        if isinstance(current, float):
            return float(text)
    except (KeyError, ValueError):
        raise ValueError(f"--realism {spec!r}: {item!r}: {text!r} is not a {type(current).__name__}") from None
    return text


def resolve_realism(spec: str | RealismProfile | None) -> RealismProfile:
    """``"hardware"``, ``"hardware:camera=off,ft=off"``, ``"ideal:ft=on"``,
    ``"hardware:ft.noise_force=1.75"`` (one value of a factor) or a profile."""
    if isinstance(spec, RealismProfile):
        return spec
    text = (spec or DEFAULT_REALISM).strip()
    name, _, rest = text.partition(":")
    if name not in PROFILES:
        raise ValueError(f"--realism {text!r}: profile {name!r}; known: {', '.join(PROFILES)}")
    switches: dict[str, bool] = {}
    profile = PROFILES[name]
    for item in filter(None, (part.strip() for part in rest.split(","))):
        key, eq, value = item.partition("=")
        factor, dot, field_name = key.partition(".")
        if factor not in FACTORS:
            raise ValueError(f"--realism {text!r}: factor {factor!r}; known: {', '.join(FACTORS)}")
        if dot:
            current = getattr(profile, factor)
            names = [f.name for f in dataclasses.fields(current) if f.name != "enabled"]
            if not eq or field_name not in names:
                raise ValueError(f"--realism {text!r}: {item!r}: expected {factor}.FIELD=VALUE, FIELD one of "
                                 f"{', '.join(names)}")
            parsed = _parse_value(value, text, item, getattr(current, field_name))
            try:
                profile = profile.with_values(factor, **{field_name: parsed})
            except ValueError as exc:  # out of its range: the factor's own line, after the flag's words
                raise ValueError(f"--realism {text!r}: {exc}") from None
            continue
        if not eq or value not in ("on", "off"):
            raise ValueError(f"--realism {text!r}: {item!r}: expected FACTOR=on|off or FACTOR.FIELD=VALUE")
        switches[factor] = value == "on"
    return profile.switched(**switches)


def fold_factor_flags(argv: list[str]) -> list[str]:
    """Turn ``--realism.FACTOR on|off`` (and ``--realism.FACTOR=off``) into one ``--realism SPEC``,
    so that every tyro command takes a plain string field ``realism``."""
    base: str | None = None
    switches: list[str] = []
    out: list[str] = []
    i = 0
    while i < len(argv):
        arg = argv[i]
        if arg.startswith("--realism."):
            key, eq, value = arg[len("--realism."):].partition("=")
            if not eq:
                if i + 1 >= len(argv):
                    raise ValueError(f"{arg}: expected on or off after it")
                value, i = argv[i + 1], i + 1
            switches.append(f"{key}={value}")
        elif arg == "--realism" and i + 1 < len(argv):
            base, i = argv[i + 1], i + 1
        elif arg.startswith("--realism="):
            base = arg.partition("=")[2]
        else:
            out.append(arg)
        i += 1
    if base is None and not switches:
        return out
    text = base or COMMAND_REALISM  # a factor flag alone switches a factor of the commands' default
    if switches:
        text += ("," if ":" in text else ":") + ",".join(switches)
    resolve_realism(text)  # fail here, with the flag's own words
    return [*out, "--realism", text]


def realism_attrs(profile: RealismProfile) -> dict[str, Any]:
    """What a store (and so every run trained on it) records: the spec string and the full values."""
    return {"realism": profile.spec, "realism_profile": profile.to_dict()}


def realism_from_attrs(attrs: dict[str, Any]) -> RealismProfile:
    """The profile a store was collected under; stores from before profiles existed are ``ideal``."""
    if "realism_profile" in attrs:
        d = dict(attrs["realism_profile"])
        d.pop("spec", None)
        return RealismProfile.from_dict(d)
    return resolve_realism(attrs.get("realism", "ideal"))


def check_same_realism(asked: RealismProfile, trained: RealismProfile, where: str, allow_other: bool) -> bool:
    """True when ``asked`` differs from ``trained`` and that was allowed; raises when not allowed."""
    if asked.to_dict() == trained.to_dict():
        return False
    if not allow_other:
        raise ValueError(f"--realism {asked.spec}: differs from the profile {where} was collected under "
                         f"({trained.spec}); pass --other-realism to evaluate it there anyway (a domain shift)")
    return True


__all__ = ["CameraFactor", "ControllerFactor", "DEFAULT_REALISM", "FACTORS", "FTFactor", "HARDWARE_2_OPERATOR", "OperatorFactor",
           "COMMAND_REALISM", "PROFILES", "PartsFactor", "RealismProfile", "check_same_realism", "fold_factor_flags", "realism_attrs",
           "realism_from_attrs", "resolve_realism"]
