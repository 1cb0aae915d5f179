"""Test doubles at the hardware boundary: a fake ur_rtde pair, a fake OpenCV capture and a fake
pyspacemouse (:class:`FakeSpaceMouse`).

:class:`FakeRTDEControl` and :class:`FakeRTDEReceive` have the methods ``URRobot`` uses, with the
names, parameter order and defaults of ``rtde_control.RTDEControlInterface`` and
``rtde_receive.RTDEReceiveInterface`` (ur-rtde 1.6.5; ``tests/robot/test_fakes.py`` compares them
with the real module's signatures). Both share a :class:`FakeUR`, which

- records every call as ``(name, args, monotonic time, thread name)`` in ``calls``;
- can be scripted: ``force`` (the base-frame wrench ``getActualTCPForce`` returns, a list or a
  function of the state), ``stall`` (seconds a method sleeps before returning, by name) and
  ``fail`` (an exception a method raises, by name);
- moves the TCP kinematically: ``moveL`` jumps to the pose; each ``forceMode`` cycle moves the TCP
  by ``admittance`` (m/s per N) times the commanded force in the task frame, so a push along tool
  z inserts.
"""

from __future__ import annotations

import datetime as dt
import threading
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from connector_bc.robot.frames import rotvec_to_matrix


@dataclass
class FakeUR:
    tcp_pose: list[float] = field(default_factory=lambda: [0.4, 0.0, 0.3, np.pi, 0.0, 0.0])
    force: list[float] | Callable[[FakeUR], Sequence[float]] = field(default_factory=lambda: [0.0] * 6)
    stall: dict[str, float] = field(default_factory=dict)
    fail: dict[str, BaseException] = field(default_factory=dict)
    admittance: float = 0.0
    protective_stop: bool = False
    calls: list[tuple[str, tuple, float, str]] = field(default_factory=list)
    script_running: bool = True
    force_mode: bool = False
    _lock: threading.Lock = field(default_factory=threading.Lock, repr=False)

    def call(self, name: str, *args: Any) -> None:
        with self._lock:
            self.calls.append((name, args, time.monotonic(), threading.current_thread().name))
        if name in self.stall:
            time.sleep(self.stall[name])
        if name in self.fail:
            raise self.fail[name]

    def names(self) -> list[str]:
        with self._lock:
            return [c[0] for c in self.calls]

    def of(self, name: str) -> list[tuple]:
        """The argument tuples of every call to ``name``."""
        with self._lock:
            return [c[1] for c in self.calls if c[0] == name]


class FakeRTDEControl:
    """rtde_control.RTDEControlInterface, faked."""

    def __init__(self, hostname: str, frequency: float = -1.0, flags: int = 1, ur_cap_port: int = 50002,
                 rt_priority: int = 0, *, ur: FakeUR | None = None) -> None:
        self.ur = ur if ur is not None else FakeUR()
        self.period = 1.0 / (frequency if frequency > 0 else 500.0)
        self.ur.call("__init__", hostname, frequency)

    def forceMode(self, task_frame: list[float], selection_vector: list[int], wrench: list[float], type: int,  # noqa: A002, N802
                  limits: list[float]) -> bool:
        self.ur.call("forceMode", list(task_frame), list(selection_vector), list(wrench), type, list(limits))
        self.ur.force_mode = True
        if self.ur.admittance:
            rot = rotvec_to_matrix(task_frame[3:6])
            f = np.asarray(wrench[:3]) * np.asarray(selection_vector[:3])
            pose = np.asarray(self.ur.tcp_pose, dtype=np.float64)
            pose[:3] += rot @ f * self.ur.admittance * self.period
            self.ur.tcp_pose = pose.tolist()
        return True

    def forceModeStop(self) -> bool:  # noqa: N802
        self.ur.call("forceModeStop")
        self.ur.force_mode = False
        return True

    def forceModeSetDamping(self, damping: float) -> bool:  # noqa: N802
        self.ur.call("forceModeSetDamping", damping)
        return True

    def forceModeSetGainScaling(self, scaling: float) -> bool:  # noqa: N802
        self.ur.call("forceModeSetGainScaling", scaling)
        return True

    def zeroFtSensor(self) -> bool:  # noqa: N802
        self.ur.call("zeroFtSensor")
        return True

    def setPayload(self, mass: float, cog: list[float]) -> bool:  # noqa: N802
        self.ur.call("setPayload", mass, list(cog))
        return True

    def setTcp(self, tcp_offset: list[float]) -> bool:  # noqa: N802
        self.ur.call("setTcp", list(tcp_offset))
        return True

    def moveL(self, pose: list[float], speed: float = 0.25, acceleration: float = 1.2,  # noqa: N802
              asynchronous: bool = False) -> bool:
        self.ur.call("moveL", list(pose), speed, acceleration, asynchronous)
        self.ur.tcp_pose = list(pose)
        return True

    def initPeriod(self) -> dt.timedelta:  # noqa: N802
        self.ur.call("initPeriod")
        return dt.timedelta(seconds=time.monotonic())

    def waitPeriod(self, t_cycle_start: dt.timedelta) -> None:  # noqa: N802
        self.ur.call("waitPeriod")
        remaining = t_cycle_start.total_seconds() + self.period - time.monotonic()
        if remaining > 0:
            time.sleep(remaining)

    def stopScript(self) -> None:  # noqa: N802
        self.ur.call("stopScript")
        self.ur.script_running = False
        self.ur.force_mode = False

    def reuploadScript(self) -> bool:  # noqa: N802
        self.ur.call("reuploadScript")
        self.ur.script_running = True
        return True

    def isProgramRunning(self) -> bool:  # noqa: N802
        self.ur.call("isProgramRunning")
        return self.ur.script_running

    def isConnected(self) -> bool:  # noqa: N802
        return True

    def disconnect(self) -> None:
        self.ur.call("disconnect")


class FakeRTDEReceive:
    """rtde_receive.RTDEReceiveInterface, faked."""

    def __init__(self, hostname: str, frequency: float = -1.0, variables: list[str] = [],  # noqa: B006 - as ur_rtde
                 verbose: bool = False, use_upper_range_registers: bool = False, rt_priority: int = 0, *,
                 ur: FakeUR | None = None) -> None:
        self.ur = ur if ur is not None else FakeUR()
        self._t0 = time.monotonic()
        self.ur.call("receive.__init__", hostname, frequency)

    def getActualTCPPose(self) -> list[float]:  # noqa: N802
        self.ur.call("getActualTCPPose")
        return list(self.ur.tcp_pose)

    def getActualTCPForce(self) -> list[float]:  # noqa: N802
        self.ur.call("getActualTCPForce")
        force = self.ur.force(self.ur) if callable(self.ur.force) else self.ur.force
        return [float(v) for v in force]

    def getTimestamp(self) -> float:  # noqa: N802
        return time.monotonic() - self._t0

    def isProtectiveStopped(self) -> bool:  # noqa: N802
        return self.ur.protective_stop

    def isEmergencyStopped(self) -> bool:  # noqa: N802
        return False

    def isConnected(self) -> bool:  # noqa: N802
        return True

    def disconnect(self) -> None:
        self.ur.call("receive.disconnect")


def fake_rtde_pair(ur: FakeUR | None = None, hostname: str = "fake", frequency: float = 500.0
                   ) -> tuple[FakeRTDEControl, FakeRTDEReceive, FakeUR]:
    ur = ur if ur is not None else FakeUR()
    return FakeRTDEControl(hostname, frequency, ur=ur), FakeRTDEReceive(hostname, frequency, ur=ur), ur


class FakeCapture:
    """cv2.VideoCapture, faked: ``frames`` are returned in turn (then the last one forever); an entry
    ``None`` is a failed read. ``delay`` seconds per read (a webcam blocks until the next frame)."""

    def __init__(self, frames: Sequence[np.ndarray | None] | None = None, delay: float = 0.0,
                 shape: tuple[int, ...] = (480, 640, 3)) -> None:
        self._frames = list(frames) if frames is not None else [np.full(shape, 128, np.uint8)]
        self.delay = delay
        self.reads = 0
        self.props: dict[int, float] = {}
        self.released = False
        self.frozen = False
        """True: ``read`` blocks (a stalled camera) until unfrozen or released."""

    def read(self) -> tuple[bool, np.ndarray | None]:
        while self.frozen and not self.released:
            time.sleep(0.002)
        if self.delay:
            time.sleep(self.delay)
        frame = self._frames[min(self.reads, len(self._frames) - 1)]
        self.reads += 1
        return (frame is not None), frame

    def set(self, prop: int, value: float) -> bool:
        self.props[prop] = value
        return True

    def get(self, prop: int) -> float:
        return self.props.get(prop, 0.0)

    def isOpened(self) -> bool:  # noqa: N802
        return not self.released

    def release(self) -> None:
        self.released = True


class FakeSpaceMouseState:
    """What ``pyspacemouse``'s device ``read()`` returns: six axes in [-1, 1] and the buttons."""

    def __init__(self, x: float = 0.0, y: float = 0.0, z: float = 0.0, roll: float = 0.0, pitch: float = 0.0,
                 yaw: float = 0.0, buttons: Sequence[int] = (0, 0)) -> None:
        self.x, self.y, self.z, self.roll, self.pitch, self.yaw = x, y, z, roll, pitch, yaw
        self.buttons = list(buttons)


class FakeSpaceMouse:
    """The ``pyspacemouse`` module, faked: ``SpaceMouseController(module=FakeSpaceMouse(states))``.

    ``states`` are returned by the device's ``read()`` in turn, then the last one forever; ``reads``
    counts them. ``connected`` empty: no device (``TeleopUnavailable``)."""

    class AxisConvention:
        HID_Z_UP = "hid_z_up"

    def __init__(self, states: Sequence[FakeSpaceMouseState] | None = None,
                 connected: Sequence[str] = ("SpaceMouse Compact",)) -> None:
        self.states = list(states) if states else [FakeSpaceMouseState()]
        self.connected = list(connected)
        self.reads = 0
        self.closed = False
        self.opened: dict[str, Any] = {}

    def get_connected_devices(self) -> list[str]:
        return list(self.connected)

    def open(self, **kwargs: Any) -> FakeSpaceMouse:
        self.opened = dict(kwargs)
        return self

    def read(self) -> FakeSpaceMouseState:
        state = self.states[min(self.reads, len(self.states) - 1)]
        self.reads += 1
        return state

    def close(self) -> None:
        self.closed = True
