"""Teleoperation: a SpaceMouse adapter (pyspacemouse 2.1.0), a keyboard adapter and the viewer.

Both adapters are :class:`~connector_bc.demos.recorder.Controller` s: ``select_action`` returns the
normalised target wrench (6,) in [-1, 1], tool frame (docs/ARCHITECTURE.md: +z pushes into the
socket). The operator watches the scene in MuJoCo's passive viewer (:func:`open_viewer`).

**SpaceMouse axes.** The device is opened with ``AxisConvention.HID_Z_UP`` (x right, y away from
the operator, z up; roll/pitch/yaw right-handed about them). With the operator facing the scene,
the tool frame is that frame turned 180° about x (tool z points down into the socket), so:

| action | meaning        | SpaceMouse axis | sign | motion of the cap          |
|--------|----------------|-----------------|------|----------------------------|
| 0      | Fx             | x               | +1   | push right                 |
| 1      | Fy             | y               | -1   | pull towards you           |
| 2      | Fz (insertion) | z               | -1   | press down                 |
| 3      | Tx             | roll            | +1   | tilt right side down       |
| 4      | Ty             | pitch           | -1   | tilt back (towards you)    |
| 5      | Tz (yaw)       | yaw             | -1   | twist clockwise from above |

Deflection -> target wrench: ``a = sign · gain · dz(v)``, clipped to [-1, 1], where v ∈ [-1, 1] is
pyspacemouse's scaled deflection and ``dz`` removes a dead zone and rescales the rest to [0, 1]
(``dz(v) = sign(v)·max(0, |v| − d)/(1 − d)``). Holding ``discard_button`` drops the episode.

**Keyboard.** The viewer reports key presses (and auto-repeats while held); each press commands its
axis at ±``level`` for ``hold_s`` seconds, so holding a key gives a steady command:

| keys    | action               | keys    | action       |
|---------|----------------------|---------|--------------|
| D / A   | +Fx / -Fx            | L / J   | +Tx / -Tx    |
| S / W   | +Fy / -Fy            | I / K   | +Ty / -Ty    |
| F / R   | +Fz push in / pull   | E / Q   | +Tz / -Tz    |
| Space   | all zero             | Backspace | discard the episode |

(The viewer also binds some letters to its own display toggles; change ``KeyboardConfig.keymap``
if one gets in the way.)

No display or no SpaceMouse raises :class:`TeleopUnavailable` at once, never a hang.
"""

from __future__ import annotations

import os
import queue
import sys
import threading
from collections.abc import Callable
from dataclasses import dataclass, field
from types import ModuleType
from typing import Any

import numpy as np

from connector_bc.demos.recorder import EpisodeAborted


class TeleopUnavailable(RuntimeError):
    """Teleoperation cannot start here (no display, no device, no HID library)."""


# (pyspacemouse axis name, sign) per action index; see the module docstring.
SPACEMOUSE_AXES: tuple[tuple[str, float], ...] = (
    ("x", 1.0),
    ("y", -1.0),
    ("z", -1.0),
    ("roll", 1.0),
    ("pitch", -1.0),
    ("yaw", -1.0),
)


def _dead_zone(v: np.ndarray, d: float) -> np.ndarray:
    return np.sign(v) * np.maximum(0.0, np.abs(v) - d) / (1.0 - d)


@dataclass(frozen=True)
class SpaceMouseConfig:
    deadzone: float = 0.05
    """Deflections below this fraction of full scale command zero."""
    gain: tuple[float, float, float, float, float, float] = (1.0, 1.0, 1.0, 1.0, 1.0, 1.0)
    axes: tuple[tuple[str, float], ...] = SPACEMOUSE_AXES
    device: str | None = None
    """A pyspacemouse device name (e.g. "SpaceMouse Compact"); None = the first one found."""
    discard_button: int | None = 1
    """Index of the button that discards the episode in progress (None = none)."""

    def __post_init__(self) -> None:
        if not 0 <= self.deadzone < 1:
            raise ValueError(f"deadzone must be in [0, 1), got {self.deadzone}")
        if len(self.gain) != 6 or len(self.axes) != 6:
            raise ValueError("gain and axes need one entry per action dimension (6)")
        known = ("x", "y", "z", "roll", "pitch", "yaw")
        for name, _ in self.axes:
            if name not in known:
                raise ValueError(f"unknown SpaceMouse axis {name!r}; known: {', '.join(known)}")


def _import_pyspacemouse() -> ModuleType:
    try:
        import pyspacemouse
    except (ImportError, OSError) as exc:  # easyhid needs the hidapi shared library
        raise TeleopUnavailable(f"pyspacemouse cannot be imported ({exc}); install hidapi (libhidapi-hidraw0)") from exc
    return pyspacemouse


class SpaceMouseController:
    """A 3Dconnexion SpaceMouse as a :class:`Controller`. Opens the device at construction."""

    def __init__(self, config: SpaceMouseConfig = SpaceMouseConfig(), module: ModuleType | None = None) -> None:
        self.config = config
        sm = module if module is not None else _import_pyspacemouse()
        hint = "plug one in (and allow access to /dev/hidraw*), or use --teleop keyboard or --teleop expert"
        try:
            connected = sm.get_connected_devices()
        except Exception as exc:  # RuntimeError: HID API not installed
            raise TeleopUnavailable(f"cannot enumerate HID devices ({exc}); {hint}") from exc
        if not connected:
            raise TeleopUnavailable(f"no SpaceMouse connected; {hint}")
        try:
            self._device = sm.open(
                device=config.device, nonblocking=True, axis_convention=sm.AxisConvention.HID_Z_UP
            )
        except Exception as exc:
            raise TeleopUnavailable(f"cannot open the SpaceMouse ({exc}); {hint}") from exc
        self._names = [name for name, _ in config.axes]
        self._signs = np.array([s for _, s in config.axes]) * np.asarray(config.gain)

    def reset(self) -> None:
        pass

    def read_axes(self) -> tuple[np.ndarray, list[int]]:
        """The raw deflections in ``config.axes`` order and the button states."""
        state = self._device.read()
        return np.array([getattr(state, n) for n in self._names], dtype=np.float64), list(state.buttons)

    def select_action(self, obs: dict, info: dict) -> np.ndarray:
        values, buttons = self.read_axes()
        b = self.config.discard_button
        if b is not None and b < len(buttons) and buttons[b]:
            raise EpisodeAborted("discard button pressed")
        return self.to_action(values)

    def to_action(self, values: np.ndarray) -> np.ndarray:
        """Raw deflections (``read_axes``) -> the target wrench (module docstring's table)."""
        return np.clip(self._signs * _dead_zone(values, self.config.deadzone), -1.0, 1.0).astype(np.float32)

    def close(self) -> None:
        self._device.close()


def _key(c: str) -> int:
    return ord(c.upper())  # GLFW key codes of letters are their upper-case ASCII codes


KEY_SPACE, KEY_BACKSPACE = 32, 259  # GLFW_KEY_SPACE, GLFW_KEY_BACKSPACE

DEFAULT_KEYMAP: dict[int, tuple[int, float]] = {
    _key("d"): (0, 1.0), _key("a"): (0, -1.0),
    _key("s"): (1, 1.0), _key("w"): (1, -1.0),
    _key("f"): (2, 1.0), _key("r"): (2, -1.0),
    _key("l"): (3, 1.0), _key("j"): (3, -1.0),
    _key("i"): (4, 1.0), _key("k"): (4, -1.0),
    _key("e"): (5, 1.0), _key("q"): (5, -1.0),
}  # fmt: skip


@dataclass(frozen=True)
class KeyboardConfig:
    level: float = 0.6
    """|action| a key commands (a fraction of the env's max wrench)."""
    hold_s: float = 0.25
    """How long one press (or auto-repeat) keeps its command, s."""
    control_hz: float = 20.0
    keymap: dict[int, tuple[int, float]] = field(default_factory=lambda: dict(DEFAULT_KEYMAP))
    zero_key: int = KEY_SPACE
    discard_key: int = KEY_BACKSPACE

    def __post_init__(self) -> None:
        if not 0 < self.level <= 1:
            raise ValueError(f"level must be in (0, 1], got {self.level}")
        if self.hold_s <= 0 or self.control_hz <= 0:
            raise ValueError("hold_s and control_hz must be > 0")
        for key, (axis, _) in self.keymap.items():
            if not 0 <= axis < 6:
                raise ValueError(f"keymap[{key}] axis {axis} is not an action index 0..5")


class KeyboardController:
    """Keys pushed by :meth:`key_callback` (the viewer's key callback, any thread) drive the action."""

    def __init__(self, config: KeyboardConfig = KeyboardConfig()) -> None:
        self.config = config
        self._keys: queue.SimpleQueue[int] = queue.SimpleQueue()
        self._hold_steps = max(1, round(config.hold_s * config.control_hz))
        self._remaining = np.zeros(6, dtype=np.int64)
        self._command = np.zeros(6, dtype=np.float32)

    def key_callback(self, keycode: int) -> None:
        self._keys.put(int(keycode))

    def reset(self) -> None:
        self._remaining[:] = 0
        self._command[:] = 0
        while not self._keys.empty():
            self._keys.get_nowait()

    def select_action(self, obs: dict, info: dict) -> np.ndarray:
        self._remaining = np.maximum(self._remaining - 1, 0)
        while not self._keys.empty():
            key = self._keys.get_nowait()
            if key == self.config.discard_key:
                raise EpisodeAborted("discard key pressed")
            if key == self.config.zero_key:
                self._remaining[:] = 0
            elif key in self.config.keymap:
                axis, sign = self.config.keymap[key]
                self._command[axis] = sign * self.config.level
                self._remaining[axis] = self._hold_steps
        return np.where(self._remaining > 0, self._command, 0.0).astype(np.float32)


def require_display(environ: dict[str, str] | None = None, platform: str | None = None) -> None:
    """Raise :class:`TeleopUnavailable` when no window can open (Linux without X11/Wayland)."""
    environ = os.environ if environ is None else environ
    platform = sys.platform if platform is None else platform
    if platform.startswith("linux") and not (environ.get("DISPLAY") or environ.get("WAYLAND_DISPLAY")):
        raise TeleopUnavailable(
            "teleoperation needs a display for the MuJoCo viewer, and neither $DISPLAY nor "
            "$WAYLAND_DISPLAY is set (ssh -X, a desktop session, or use --teleop expert)"
        )


def open_viewer(
    model: Any,
    data: Any,
    *,
    key_callback: Callable[[int], None] | None = None,
    timeout_s: float = 15.0,
    launcher: Callable[..., Any] | None = None,
) -> Any:
    """``mujoco.viewer.launch_passive`` with a display check and a timeout.

    ``launch_passive`` waits forever for its window thread when GL fails; here it runs in a helper
    thread, and no handle within ``timeout_s`` raises :class:`TeleopUnavailable`.
    """
    require_display()
    if launcher is None:
        import mujoco.viewer

        launcher = mujoco.viewer.launch_passive
    result: queue.Queue[tuple[str, Any]] = queue.Queue(1)

    def target() -> None:
        try:
            result.put(("ok", launcher(model, data, key_callback=key_callback)))
        except BaseException as exc:  # noqa: BLE001 - handed to the caller
            result.put(("error", exc))

    threading.Thread(target=target, name="viewer-launch", daemon=True).start()
    try:
        kind, value = result.get(timeout=timeout_s)
    except queue.Empty:
        raise TeleopUnavailable(f"the MuJoCo viewer did not open within {timeout_s:g} s (no GL window?)") from None
    if kind == "error":
        raise TeleopUnavailable(f"the MuJoCo viewer failed to open: {value}") from value
    return value
