"""The ideal camera renders supersampled and area-filters (image format 3): its edges take
intermediate grey levels, so a fraction of a degree of yaw shows, as through a lens."""

from __future__ import annotations

import math

import mujoco
import numpy as np

from connector_bc.experiments.report_notes import images_note
from connector_bc.sim.env import ConnectorInsertionEnv
from connector_bc.sim.webcam import IMAGE_FORMAT, image_format, to_gray


def test_a_half_degree_turn_shows_in_more_pixels_than_in_an_aliased_render():
    env = ConnectorInsertionEnv("D", "positioning", image_size=96, realism="ideal")
    aliased_renderer = mujoco.Renderer(env.model, 96, 96)
    frames, aliased = [], []
    try:
        for yaw in (0.0, 0.5):
            obs, _ = env.reset(seed=0, options={"start_pose": [0.0, 0.0, 0.0, math.radians(yaw)]})
            aliased_renderer.update_scene(env.data, camera="cam")
            frames.append(obs["image"])
            aliased.append(to_gray(aliased_renderer.render()))
    finally:
        aliased_renderer.close()
        env.close()
    assert frames[0].shape == (96, 96) and frames[0].dtype == np.uint8
    # measured: 39 grey levels against 9, and 190 changed pixels against 95
    assert len(np.unique(frames[0])) >= 3 * len(np.unique(aliased[0]))
    assert (frames[1] != frames[0]).sum() >= 1.5 * (aliased[1] != aliased[0]).sum()


def test_only_the_ideal_camera_changed_format_and_the_report_marks_older_cells_stale():
    assert image_format(camera_enabled=False) == IMAGE_FORMAT == 3 and image_format(camera_enabled=True) == 2

    def result(realism, images):
        data = {"images": images} if images != 1 else {}
        return {"config": {"data": data | ({"realism": realism} if realism != "ideal" else {})}}

    results = {"a": result("ideal", 3), "b": result("hardware", 2), "c": result("ideal", 2), "d": result("ideal", 1)}
    manifest = {"entries": [{"key": k} for k in results]}
    note = images_note(manifest, results)
    assert note.startswith("2 of 4 cells") and "1 with format 1" in note and "1 with format 2" in note
    assert images_note({"entries": [{"key": "a"}, {"key": "b"}]}, results) == ""
