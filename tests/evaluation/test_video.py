"""Episode videos: an MP4 a player can open, the scene beside the wrench plot."""

import cv2
import numpy as np

from connector_bc.evaluation.video import EpisodeVideo


def test_video_has_every_frame_and_the_plot_beside_the_scene(tmp_path):
    video = EpisodeVideo(fps=20, plot_width=160)
    for t in range(12):
        frame = np.full((96, 96, 3), 40, np.uint8)
        video.add(frame, np.array([np.sin(t), 0.5, -5.0 + t, 0.01, 0.0, -0.02]))
    path = video.write(tmp_path / "trial000_jammed.mp4", title="trial 0: jammed")
    cap = cv2.VideoCapture(str(path))
    try:
        assert int(cap.get(cv2.CAP_PROP_FRAME_COUNT)) == 12 and cap.get(cv2.CAP_PROP_FPS) == 20
        assert (int(cap.get(cv2.CAP_PROP_FRAME_WIDTH)), int(cap.get(cv2.CAP_PROP_FRAME_HEIGHT))) == (96 + 160, 96)
        cap.set(cv2.CAP_PROP_POS_FRAMES, 11)
        ok, last = cap.read()
    finally:
        cap.release()
    assert ok
    plot = last[:, 96:]
    assert plot.mean() > 200  # a white plot panel ...
    assert (np.abs(plot.astype(int) - 255).sum(axis=2) > 150).sum() > 50  # ... with the wrench curves drawn on it
    assert abs(np.median(last[10:80, 10:70]) - 40) < 10  # the scene is left as rendered (lossy codec)
