"""The fixed webcam through OpenCV: grayscale, resized to the model's input, every frame timestamped.

A background thread reads frames as fast as the camera delivers them (a webcam at 30 fps) and
keeps only the newest, with the ``time.monotonic()`` at which ``read()`` returned it. The control
loop takes the newest frame at each 20 Hz step with :meth:`Camera.latest`. A frame older than one
control period (``CameraConfig.max_age``) counts as a **dropped frame**: it is counted
(``Camera.dropped``) and the last frame is reused, as a real loop must; it never waits for the
camera. No first frame within ``open_timeout`` raises :class:`CameraError`.

``capture`` may be anything with OpenCV's ``VideoCapture`` methods (``read``, ``set``,
``isOpened``, ``release``), e.g. :class:`connector_bc.robot.fakes.FakeCapture`.
"""

from __future__ import annotations

import threading
import time
from collections.abc import Callable
from typing import Any

import numpy as np

from connector_bc.robot.config import CameraConfig, crop_side


class CameraError(RuntimeError):
    """The camera cannot be opened or delivers no frames."""


def to_model_image(frame: np.ndarray, size: int, crop: str = "none") -> np.ndarray:
    """A BGR or gray frame (H, W[, 3]) -> (size, size) uint8 grayscale."""
    import cv2

    image = np.asarray(frame)
    if image.ndim == 3:
        image = cv2.cvtColor(image, cv2.COLOR_BGR2GRAY)
    h, w = image.shape
    s = crop_side(crop, h, w)
    if s is not None:
        image = image[(h - s) // 2:(h - s) // 2 + s, (w - s) // 2:(w - s) // 2 + s]
    if image.shape != (size, size):
        image = cv2.resize(image, (size, size), interpolation=cv2.INTER_AREA)
    return np.ascontiguousarray(image, dtype=np.uint8)


def open_capture(config: CameraConfig) -> Any:
    """``cv2.VideoCapture`` with the configured size, rate and a one-frame buffer."""
    import cv2

    cap = cv2.VideoCapture(config.device)
    if not cap.isOpened():
        raise CameraError(f"cannot open camera {config.device!r} (is it plugged in? try `v4l2-ctl --list-devices`)")
    cap.set(cv2.CAP_PROP_FRAME_WIDTH, config.width)
    cap.set(cv2.CAP_PROP_FRAME_HEIGHT, config.height)
    cap.set(cv2.CAP_PROP_FPS, config.fps)
    cap.set(cv2.CAP_PROP_BUFFERSIZE, 1)
    for name, value in config.extra.items():
        prop = getattr(cv2, f"CAP_PROP_{name.upper()}", None)
        if prop is None:
            raise CameraError(f"CameraConfig.extra: unknown property {name!r} (cv2.CAP_PROP_{name.upper()})")
        cap.set(prop, value)
    return cap


class Camera:
    """The newest frame of a capture, with dropped-frame accounting. Use as a context manager."""

    def __init__(self, capture: Any, config: CameraConfig = CameraConfig(), *,
                 clock: Callable[[], float] = time.monotonic, threaded: bool = True) -> None:
        self.config = config
        self._capture = capture
        self._clock = clock
        self._lock = threading.Lock()
        self._frame: np.ndarray | None = None  # newest processed frame (size, size) uint8
        self._stamp = -np.inf
        self.frames = 0
        """Frames read from the capture."""
        self.dropped = 0
        """Steps at which the newest frame was older than ``max_age`` (the last frame was reused)."""
        self.read_failures = 0
        self._stop = threading.Event()
        self._thread: threading.Thread | None = None
        if threaded:
            self._thread = threading.Thread(target=self._run, name="camera", daemon=True)
            self._thread.start()

    @classmethod
    def open(cls, config: CameraConfig = CameraConfig()) -> Camera:
        camera = cls(open_capture(config), config)
        camera.wait_first_frame()
        return camera

    def poll(self) -> bool:
        """Read one frame from the capture (blocking as the capture does); True when one came."""
        ok, frame = self._capture.read()
        stamp = self._clock()
        if not ok or frame is None:
            self.read_failures += 1
            return False
        image = to_model_image(frame, self.config.image_size, self.config.crop)
        with self._lock:
            self._frame, self._stamp = image, stamp
            self.frames += 1
        return True

    def _run(self) -> None:
        while not self._stop.is_set():
            if not self.poll():
                time.sleep(0.005)  # a failing capture must not spin

    def wait_first_frame(self) -> None:
        deadline = time.monotonic() + self.config.open_timeout
        while time.monotonic() < deadline:
            with self._lock:
                if self._frame is not None:
                    return
            if self._thread is None:
                self.poll()
            else:
                time.sleep(0.01)
        self.close()
        raise CameraError(f"no frame from camera {self.config.device!r} within {self.config.open_timeout:g} s")

    def latest(self) -> tuple[np.ndarray, float, bool]:
        """``(image (size, size) uint8, timestamp s, dropped)`` at this instant.

        When the newest frame is older than ``max_age`` the step counts as a dropped frame and that
        last frame is reused; its own timestamp is returned, so the log shows its age.
        """
        now = self._clock()
        with self._lock:
            frame, stamp = self._frame, self._stamp
        if frame is None:
            raise CameraError("no frame yet; call wait_first_frame() first")
        dropped = now - stamp > self.config.max_age
        if dropped:
            self.dropped += 1  # no fresh frame this period: the last frame received is reused
        return frame, stamp, dropped

    def close(self) -> None:
        self._stop.set()
        if self._thread is not None and self._thread is not threading.current_thread():
            self._thread.join(timeout=1.0)
        self._capture.release()

    def __enter__(self) -> Camera:
        return self

    def __exit__(self, *exc: Any) -> None:
        self.close()
