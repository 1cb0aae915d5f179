"""`connector-bc view` and `evaluate --rerun` write an .rrd that holds the expected entities."""

from collections import defaultdict

import numpy as np
import pytest
import rerun as rr

from connector_bc.cli import main
from connector_bc.data.synthetic import write_synthetic_store
from connector_bc.viz.rerun_view import AXES, max_wrench


def read_rrd(path) -> dict[str, list]:
    """entity path -> its non-static record batches."""
    out = defaultdict(list)
    for chunk in rr.chunk.RrdReader(path).stream().collect().stream():
        if not chunk.is_static:
            out[chunk.entity_path].append(chunk.to_record_batch())
    return out


def column(batches, name: str) -> list:
    return [v for b in batches for v in b.column(b.schema.names.index(name)).to_pylist()]


@pytest.fixture
def store(tmp_path):
    return write_synthetic_store(tmp_path / "s.zarr", n_train=2, n_val=1, image_size=16, steps=(10, 14))


def test_view_saves_an_rrd_with_every_entity(store, tmp_path, capsys, monkeypatch):
    monkeypatch.delenv("DISPLAY", raising=False)
    monkeypatch.delenv("WAYLAND_DISPLAY", raising=False)
    monkeypatch.chdir(tmp_path)
    assert main(["view", str(store.path), "--episode", "1"]) == 0
    out = capsys.readouterr().out
    assert "saved s_episode1.rrd" in out and "rerun s_episode1.rrd" in out  # says how to open it
    entities = read_rrd(tmp_path / "s_episode1.rrd")
    steps = int(store.episode_lengths[1])
    assert sum(b.num_rows for b in entities["/episode/camera"]) == steps
    for axis in AXES:
        for kind in ("measured", "target"):
            assert sum(b.num_rows for b in entities[f"/episode/wrench/{axis}/{kind}"]) == steps
    ep = store.episode(1)
    fz_target = np.concatenate(column(entities["/episode/wrench/Fz/target"], "Scalars:scalars"))
    np.testing.assert_allclose(fz_target, ep["action"][:, 2] * max_wrench()[2], rtol=1e-6)  # target = action scaled
    fx = np.concatenate(column(entities["/episode/wrench/Fx/measured"], "Scalars:scalars"))
    np.testing.assert_allclose(fx, ep["wrench"][:, 0], rtol=1e-6)
    for name in ("dx_mm", "dy_mm", "dz_mm", "dyaw_deg"):
        assert sum(b.num_rows for b in entities[f"/episode/tcp_pose/{name}"]) == steps
    assert sum(b.num_rows for b in entities["/episode/depth_mm"]) == steps
    assert column(entities["/episode/actor"], "TextLog:text") == [["expert"]]
    assert column(entities["/episode/outcome"], "TextLog:text")[0][0].startswith("success")
    assert column(entities["/episode/camera"], "step") == list(range(steps))


def test_view_rejects_an_episode_out_of_range_and_writes_nothing(store, tmp_path, capsys):
    assert main(["view", str(store.path), "--episode", "9", "--save", str(tmp_path / "x.rrd")]) == 2
    assert "--episode = 9: the store has episodes 0..2" in capsys.readouterr().err
    assert not (tmp_path / "x.rrd").exists()


@pytest.mark.slow
def test_evaluate_rerun_logs_every_trial(tmp_path, capsys):
    path = tmp_path / "eval.rrd"
    assert main(["evaluate", "--policy", "expert", "--trials", "2", "--image-size", "16", "--rerun", str(path)]) == 0
    assert f"rerun {path}" in capsys.readouterr().out
    entities = read_rrd(path)
    for trial in ("trial_000", "trial_001"):
        prefix = f"/expert/{trial}"
        steps = sum(b.num_rows for b in entities[f"{prefix}/camera"])
        assert steps > 5
        assert sum(b.num_rows for b in entities[f"{prefix}/wrench/Fz/target"]) == steps
        assert sum(b.num_rows for b in entities[f"{prefix}/tcp_pose/dz_mm"]) == steps
        outcome = column(entities[f"{prefix}/outcome"], "TextLog:text")[0][0]
        assert outcome.startswith(("success", "failure: ")) and "depth" in outcome


def test_view_of_a_robot_run_folder_shows_the_policy_and_its_failure(tmp_path, capsys):
    from connector_bc.robot.runlog import EpisodeBuffer, RunLog
    from connector_bc.rollout import EpisodeResult, StepRecord

    log = RunLog(tmp_path / "run" / "runlog.zarr", image_size=8, attrs={"connector": "car_door"})
    buffer = EpisodeBuffer()
    for t in range(5):
        obs = {"image": np.full((8, 8), 10 * t, np.uint8), "wrench": np.full(6, t, np.float32)}
        info = {"time": 0.05 * t, "tcp_pose": np.array([0.0, 0.0, -1e-3 * t, 0.0])}
        a = np.full(6, 0.5, np.float32)
        buffer.add(StepRecord(t, obs, info, a, a, 0.01, False, 0, 0))
    result = EpisodeResult(np.zeros(4), success=False, steps=5, failure="jammed")
    log.add(buffer, result, connector="car_door", setup="car_door", policy="run-7", pose_index=0,
            start_pose=np.zeros(4))
    assert main(["view", str(tmp_path / "run"), "--save", str(tmp_path / "r.rrd")]) == 0
    assert "policy, failure" in capsys.readouterr().out
    entities = read_rrd(tmp_path / "r.rrd")
    assert column(entities["/episode/actor"], "TextLog:text") == [["policy"]]
    assert column(entities["/episode/outcome"], "TextLog:text") == [["failure: jammed, depth 4.00 mm"]]
    np.testing.assert_allclose(np.concatenate(column(entities["/episode/depth_mm"], "Scalars:scalars")),
                               [0, 1, 2, 3, 4], atol=1e-5)


def test_view_of_an_intervention_shows_who_acted_at_each_switch(tmp_path, monkeypatch):
    """Issue 20 asks for the actor once interventions exist (issue 16): policy, then operator, then policy."""
    from connector_bc.data.store import DemoStore, EpisodeMeta

    monkeypatch.delenv("DISPLAY", raising=False)
    s = DemoStore.create(tmp_path / "i.zarr", image_size=(8, 8), attrs={"connector": "car_door"})
    s.set_start_poses({"train": np.zeros((0, 4)), "val": np.zeros((0, 4)), "test": np.zeros((0, 4))}, {})
    steps = 8
    data = {"wrench": np.zeros((steps, 6), np.float32), "image": np.zeros((steps, 8, 8), np.uint8),
            "action": np.zeros((steps, 6), np.float32), "time": np.arange(steps) * 0.05,
            "privileged_pose": np.zeros((steps, 4), np.float32),
            "actor": np.asarray(["policy"] * 3 + ["operator"] * 3 + ["policy"] * 2)}
    s.add_episode(data, EpisodeMeta(connector="car_door", setup="car_door", source="intervention", split="train",
                                    pose_index=-1, start_pose=(0.0, 0.0, 0.005, 0.0)))
    out = tmp_path / "i.rrd"
    assert main(["view", str(s.path), "--episode", "0", "--save", str(out)]) == 0
    actor = read_rrd(out)["/episode/actor"]
    assert [v[0] for v in column(actor, "TextLog:text")] == ["policy", "operator", "policy"]
    assert column(actor, "step") == [0, 3, 6]
