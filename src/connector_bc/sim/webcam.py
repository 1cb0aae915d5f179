"""The ``camera`` factor of a realism profile: a VGA webcam, as a user would read it.

Per control step: render the scene at 640 × 480 from the webcam's pose (``sim/scene.py`` places it
at ``distance`` with ``fovy``), convert to grey, cut the centre ``crop`` × ``crop`` square, resize it
to the policy's ``image_size`` with OpenCV's area filter (what a user's preprocessing does), then
apply the sensor. (``render = "supersample"``, the default, renders only the crop's field of view
at a few times the output size instead; see ``CameraFactor``.)

    grey = clip(gain · flicker · scene + offset + N(0, read² + shot · scene))

``gain`` and ``offset`` are drawn per episode (auto exposure and gain, ambient light), ``flicker``
per frame. The noise is added at the output resolution: the area filter would average VGA noise
down, and a user's webcam applies its own denoising; both are folded into the chosen σ (no public
figure exists, REALISM_NOTES). The frame the policy gets is ``latency_steps`` steps old.

The sources of every value are in ``sim/realism.py``.
"""

from __future__ import annotations

from collections import deque

import cv2
import numpy as np

from connector_bc.sim.realism import CameraFactor, supersampled_side


IMAGE_FORMAT = 3
"""Version of the image pipeline, part of every study dataset's key (experiments/cells.py).
1: before the fix below, when ``150 * rgb[..., 1]`` and ``29 * rgb[..., 2]`` were computed in
uint8 (NumPy 2 keeps an array's dtype when multiplied by a Python int) and wrapped around: grey
levels were squeezed into 0-73 (a 3.4x loss of contrast) with a non-monotonic sawtooth on top.
2: the grey fix. 3: the ideal camera renders at ``IDEAL_SUPERSAMPLE`` x the output size and
area-filters, as the webcam did from 2 on. The webcam's images did not change, so a profile with
the camera factor on keeps format 2 (:func:`image_format`)."""
WEBCAM_IMAGE_FORMAT = 2
IDEAL_SUPERSAMPLE = 2
"""An aliased render snaps every edge to whole pixels. At 96 px a 1 degree yaw of D moves its
corners by under a pixel: a linear probe of raw aliased pixels reads D's yaw to 1.13 degrees RMSE
(R² 0.85), of 2x supersampled ones to 0.24 (R² 0.99; 4x: 0.22), issue 13, docs/results/table4. A
lens and a sensor's pixel area filter edges the same way, so the anti-aliased frame is the faithful
one. Its cost, from an ad-hoc loop on the loaded 2-core VM: 6.1 ms per 96 px step aliased and
11.9 ms at 4x in one run, 8.3 ms at 2x in another (docs/results/README.md, sim-speed)."""


def image_format(camera_enabled: bool) -> int:
    """The image format of a profile's frames: the webcam's, or the ideal camera's."""
    return WEBCAM_IMAGE_FORMAT if camera_enabled else IMAGE_FORMAT


def ideal_render_side(image_size: int) -> int:
    """The side the ideal camera renders at before :func:`area_downsample`."""
    return supersampled_side(IDEAL_SUPERSAMPLE, image_size)


def area_downsample(gray: np.ndarray, image_size: int) -> np.ndarray:
    """A supersampled grey render to ``image_size`` square: OpenCV's area filter, a pixel's mean."""
    return cv2.resize(gray, (image_size, image_size), interpolation=cv2.INTER_AREA)


def to_gray(rgb: np.ndarray) -> np.ndarray:
    """ITU-R 601 luma in integer arithmetic (every channel widened first: see IMAGE_FORMAT)."""
    x = rgb.astype(np.uint16)
    return ((77 * x[..., 0] + 150 * x[..., 1] + 29 * x[..., 2]) >> 8).astype(np.uint8)


class WebcamModel:
    def __init__(self, factor: CameraFactor, image_size: int):
        if not factor.enabled:
            raise ValueError("WebcamModel: the camera factor is off")
        self.factor = factor
        self.image_size = image_size
        self._frames: deque[np.ndarray] = deque(maxlen=factor.latency_steps + 1)
        self._gain, self._offset = 1.0, 0.0

    def reset(self, rng: np.random.Generator) -> None:
        f = self.factor
        self._rng = rng
        self._gain = 1.0 + rng.uniform(-f.exposure_spread, f.exposure_spread)
        self._offset = rng.uniform(-f.offset_spread, f.offset_spread)
        self._frames.clear()

    def preprocess(self, rgb: np.ndarray) -> np.ndarray:
        """VGA RGB -> the policy's grey square, before the sensor's noise."""
        f = self.factor
        gray = to_gray(rgb)
        if f.render == "vga":
            h, w = gray.shape
            crop = f.crop_px(self.image_size)
            top, left = (h - crop) // 2, (w - crop) // 2
            square = gray[top:top + crop, left:left + crop]
        else:  # already the crop's field of view, at supersample x the output size
            square = gray
        return area_downsample(square, self.image_size)

    def expose(self, scene: np.ndarray) -> np.ndarray:
        f = self.factor
        x = scene.astype(np.float32)
        gain = self._gain * (1.0 + f.flicker * self._rng.standard_normal())
        var = f.read_noise**2 + f.shot_noise * x
        x = gain * x + self._offset + np.sqrt(var) * self._rng.standard_normal(x.shape).astype(np.float32)
        return np.clip(np.rint(x), 0, 255).astype(np.uint8)

    def frame(self, rgb: np.ndarray) -> np.ndarray:
        """Take this step's VGA render; return the frame the policy sees now (``latency_steps`` old)."""
        self._frames.append(self.expose(self.preprocess(rgb)))
        return self._frames[0]


__all__ = ["IMAGE_FORMAT", "WebcamModel", "to_gray"]
