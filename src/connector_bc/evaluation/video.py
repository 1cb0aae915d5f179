"""Episode videos: the env's render with the measured wrench drawn as a small plot beside it."""

from __future__ import annotations

from pathlib import Path

import cv2
import numpy as np

_COLORS = [(230, 80, 60), (60, 180, 75), (40, 110, 230)]  # x, y, z in RGB


class EpisodeVideo:
    """Collects frames and wrenches of one episode; ``write`` draws the plot and saves an MP4."""

    def __init__(self, fps: int = 20, plot_width: int = 320):
        self.fps = fps
        self.plot_width = plot_width
        self.frames: list[np.ndarray] = []
        self.wrenches: list[np.ndarray] = []

    def add(self, frame: np.ndarray, wrench: np.ndarray) -> None:
        self.frames.append(frame)
        self.wrenches.append(np.asarray(wrench, dtype=float))

    def _plot(self, upto: int, height: int, scale: np.ndarray) -> np.ndarray:
        w = self.plot_width
        canvas = np.full((height, w, 3), 255, np.uint8)
        history = np.array(self.wrenches[: upto + 1])
        n_max = max(len(self.wrenches), 2)
        for row, (label, cols) in enumerate([("force N", slice(0, 3)), ("torque N.m", slice(3, 6))]):
            top, h = row * height // 2, height // 2
            mid = top + h // 2
            cv2.line(canvas, (0, mid), (w, mid), (200, 200, 200), 1)
            cv2.putText(canvas, f"{label} (+-{scale[row]:.2g})", (4, top + 14), cv2.FONT_HERSHEY_SIMPLEX, 0.4,
                        (0, 0, 0), 1, cv2.LINE_AA)
            for i, (name, color) in enumerate(zip("xyz", _COLORS, strict=True)):  # the legend
                cv2.putText(canvas, name, (w - 42 + 12 * i, top + 14), cv2.FONT_HERSHEY_SIMPLEX, 0.45, color, 1,
                            cv2.LINE_AA)
            for axis, color in zip(range(cols.start, cols.stop), _COLORS, strict=True):
                values = history[:, axis] / scale[row]
                pts = np.stack([np.arange(len(values)) * (w - 1) / (n_max - 1),
                                mid - np.clip(values, -1, 1) * (h // 2 - 4)], axis=1).astype(np.int32)
                if len(pts) > 1:
                    cv2.polylines(canvas, [pts], False, color, 1, cv2.LINE_AA)
        return canvas

    def write(self, path: Path, title: str = "") -> Path:
        path.parent.mkdir(parents=True, exist_ok=True)
        arr = np.array(self.wrenches)
        scale = np.array([max(np.abs(arr[:, :3]).max(), 1.0), max(np.abs(arr[:, 3:]).max(), 0.01)])
        height = self.frames[0].shape[0]
        width = self.frames[0].shape[1] + self.plot_width
        writer = cv2.VideoWriter(str(path), cv2.VideoWriter_fourcc(*"mp4v"), self.fps, (width, height))
        if not writer.isOpened():
            raise RuntimeError(f"{path}: OpenCV could not open an MP4 writer (codec mp4v)")
        try:
            for i, frame in enumerate(self.frames):
                image = np.concatenate([frame, self._plot(i, height, scale)], axis=1)
                if title:
                    cv2.putText(image, f"{title}  t={i}", (6, height - 8), cv2.FONT_HERSHEY_SIMPLEX, 0.45,
                                (255, 255, 0), 1, cv2.LINE_AA)
                writer.write(cv2.cvtColor(image, cv2.COLOR_RGB2BGR))
        finally:
            writer.release()
        return path
