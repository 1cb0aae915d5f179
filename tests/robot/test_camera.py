"""The camera on a fake capture: grayscale, resized, timestamped; stale frames count as dropped."""

from __future__ import annotations

import time

import numpy as np
import pytest

from connector_bc.robot.camera import Camera, CameraError, to_model_image
from connector_bc.robot.config import CameraConfig
from connector_bc.robot.fakes import FakeCapture


class Clock:
    def __init__(self):
        self.t = 100.0

    def __call__(self):
        return self.t


def _frame(value: int) -> np.ndarray:
    frame = np.zeros((480, 640, 3), np.uint8)
    frame[..., :] = value  # B = G = R: gray equals value
    return frame


def test_to_model_image_gray_and_size():
    frame = np.zeros((480, 640, 3), np.uint8)
    frame[..., 2] = 255  # pure red in BGR
    image = to_model_image(frame, 224)
    assert image.shape == (224, 224) and image.dtype == np.uint8
    assert abs(int(image[0, 0]) - 76) <= 1  # 0.299 * 255
    assert to_model_image(frame, 96, crop="center").shape == (96, 96)


def test_a_region_of_interest_is_the_centre_square_of_n_native_px_and_a_bad_one_is_refused():
    frame = np.zeros((480, 640), np.uint8)
    frame[240 - 48:240 + 48, 320 - 48:320 + 48] = 200  # the 96 x 96 px around the socket
    roi = to_model_image(frame, 96, crop="center:96")
    assert roi.shape == (96, 96) and np.all(roi == 200)  # native px: nothing resized, nothing outside
    with pytest.raises(ValueError, match=r"CameraConfig.crop = 'center:600': expected none, center or center:N "
                                         r"with N in \[16, 480\] px"):
        CameraConfig(crop="center:600")


def test_dropped_frames_are_counted_and_the_last_frame_reused():
    clock = Clock()
    cam = Camera(FakeCapture([_frame(10), _frame(20), None]), CameraConfig(image_size=32, max_age=0.05),
                 clock=clock, threaded=False)
    assert cam.poll()  # frame 10 at t = 100.000
    clock.t += 0.01
    image, stamp, dropped = cam.latest()
    assert not dropped and stamp == 100.0 and image.shape == (32, 32) and image[0, 0] == 10
    clock.t += 0.07  # no new frame for 80 ms: older than one period
    image, stamp, dropped = cam.latest()
    assert dropped and cam.dropped == 1 and image[0, 0] == 10 and stamp == 100.0
    assert cam.poll()  # frame 20 arrives
    image, stamp, dropped = cam.latest()
    assert not dropped and image[0, 0] == 20 and stamp == pytest.approx(100.08)
    assert not cam.poll() and cam.read_failures == 1  # a failed read keeps the last frame
    clock.t += 0.051
    image, _, dropped = cam.latest()
    assert dropped and cam.dropped == 2 and image[0, 0] == 20
    cam.close()


def test_threaded_camera_on_a_stalling_capture():
    capture = FakeCapture([_frame(50)], delay=0.01)
    with Camera(capture, CameraConfig(image_size=16, max_age=0.05)) as cam:
        cam.wait_first_frame()
        _, _, dropped = cam.latest()
        assert not dropped
        capture.frozen = True  # the camera stops delivering
        time.sleep(0.1)
        image, stamp, dropped = cam.latest()
        assert dropped and cam.dropped == 1 and image[0, 0] == 50
        assert time.monotonic() - stamp > 0.05
    assert capture.released


def test_no_first_frame_raises():
    cam = Camera(FakeCapture([None]), CameraConfig(open_timeout=0.05), threaded=False)
    with pytest.raises(CameraError, match="no frame"):
        cam.wait_first_frame()
