"""`connector-bc improve` end to end at the tiny preset: a round, interrupted and resumed."""

from __future__ import annotations

import json

import numpy as np
import pytest

from connector_bc.cli import main
from connector_bc.data.store import DemoStore
from connector_bc.evaluation.runner import pose_to_dict


@pytest.fixture(scope="module")
def tiny_run(tmp_path_factory):
    root = tmp_path_factory.mktemp("improve")
    data = root / "tiny.zarr"
    assert main(["collect", "--realism", "ideal", "--connector", "D", "--demos", "3", "--val", "1", "--test", "2", "--image-size", "32",
                 "--out", str(data), "--seed", "0"]) == 0
    run = root / "run"
    assert main(["train", "--data", str(data), "--out", str(run), "--preset", "tiny", "--trials", "0",
                 "--no-progress", "--threads", "1"]) == 0
    return data, run


@pytest.mark.slow
def test_a_tiny_improve_round_resumes_after_ctrl_c(tiny_run, tmp_path, monkeypatch):
    import connector_bc.improve.loop as loop

    data, run = tiny_run
    out = tmp_path / "improve"
    args = ["improve", "--policy", str(run), "--out", str(out), "--rounds", "1", "--episodes", "2", "--trials", "1",
            "--no-progress"]
    real = loop._Chain.train
    monkeypatch.setattr(loop._Chain, "train", lambda self, r: (_ for _ in ()).throw(KeyboardInterrupt))
    assert main(args) == 130  # Ctrl-C after the rollouts: they are kept
    lines = (out / "round1" / "rollouts.jsonl").read_text().splitlines()
    assert len(lines) == 2
    stored = DemoStore.open(out / "data.zarr").n_episodes
    monkeypatch.setattr(loop._Chain, "train", real)
    assert main(args) != 0  # no --resume: refused
    assert main([*args, "--resume"]) == 0
    assert (out / "round1" / "rollouts.jsonl").read_text().splitlines() == lines  # not rolled out again
    store = DemoStore.open(out / "data.zarr")
    assert store.n_episodes == stored and store.format_version == 3
    assert DemoStore.open(data).n_episodes == 4  # the run's own store is untouched
    table = json.loads((out / "improve.json").read_text())
    assert [r["round"] for r in table["rounds"]] == [0, 1]
    rows = table["rounds"]
    logged = [json.loads(line) for line in lines]
    assert rows[1]["operator_steps"] == sum(r["operator_steps"] for r in logged)
    assert rows[1]["stored"] == sum(1 for r in logged if r["stored"]) == \
        int((store.episodes_table()["source"] == "intervention").sum())
    for name in ("improve.md", "improve.png", "round1/best/model.safetensors", "round1/evaluation.json",
                 "round0/evaluation.json"):
        assert (out / name).is_file(), name
    assert json.loads((out / "round1" / "dataset.json").read_text())["path"] == str((out / "data.zarr").resolve())
    assert "| 1 |" in (out / "improve.md").read_text()
    # the final round on fresh poses, added to the finished chain; the baseline gets the same poses
    assert main([*args, "--resume", "--fresh-trials", "2"]) == 0
    table = json.loads((out / "improve.json").read_text())
    assert set(table["fresh"]) == {"0", "1"} and table["fresh"]["1"]["trials"] == 2
    fresh = json.loads((out / "round1" / "evaluation_fresh2.json").read_text())
    poses = [t["start_pose"] for t in fresh["episodes"]]
    test = [pose_to_dict(t) for t in DemoStore.open(data).start_poses()["test"]]
    assert len(poses) == 2 and not any(p == t for p in poses for t in test)
    assert "fresh poses" in (out / "improve.md").read_text()
    base = tmp_path / "more-demos"
    assert main(["improve", "--policy", str(run), "--out", str(base), "--rounds", "1", "--trials", "1",
                 "--baseline", "more-demos", "--match", str(out), "--fresh-trials", "2", "--no-progress"]) == 0
    theirs = json.loads((base / "round1" / "evaluation_fresh2.json").read_text())
    assert [t["start_pose"] for t in theirs["episodes"]] == poses
    for name in ("evaluation.json", "evaluation_fresh2.json"):  # round 0 is the same policy on the same poses
        mine, matched = (json.loads((d / "round0" / name).read_text()) for d in (base, out))
        assert mine.pop("copied_from") == str(out / "round0" / name) and mine == matched
    rep = tmp_path / "report"
    assert main(["improve", "report", "--chains", str(out), "--baselines", str(base), "--out", str(rep)]) == 0
    report = json.loads((rep / "improve_report.json").read_text())
    assert [r["round"] for r in report["more_demos"]["rounds"]] == [0, 1]
    assert report["corrections"]["fresh"]["1"]["trials"] == 2 and (rep / "improve_report.png").is_file()
    assert "| 1 |" in (rep / "improve_report.md").read_text()
    assert main(["improve", "report", "--chains", str(out), "--baselines", str(out), "--out", str(rep)]) == 2


@pytest.mark.slow
def test_gate_none_stores_the_policys_own_successes_for_its_pose_head_only(tiny_run, tmp_path, monkeypatch):
    import dataclasses

    import connector_bc.rollout as rollout
    from connector_bc.improve.loop import ImproveConfig, self_labelled_run

    data, plain = tiny_run
    with pytest.raises(ValueError, match=r"train_config.json: pose_head = off; --gate none"):
        self_labelled_run(ImproveConfig(policy=plain, out=tmp_path / "x", rounds=1, episodes=1, gate="none"),
                          plain, tmp_path / "x")
    with pytest.raises(ValueError, match="--gate none: takes no --baseline"):
        ImproveConfig(policy=plain, out=tmp_path / "y", gate="none", baseline="more-demos", demo_steps=5).check()
    run = tmp_path / "pose_run"
    assert main(["train", "--data", str(data), "--out", str(run), "--preset", "tiny", "--trials", "0", "--no-progress",
                 "--threads", "1", "--pose-head", "input"]) == 0
    real = rollout.run_episode
    calls = []

    def first_succeeds(*args, **kwargs):  # a tiny policy inserts nothing: let its first rollout count as one
        assert kwargs.get("gate") is None  # the policy drives alone
        result = real(*args, **kwargs)
        calls.append(result)
        return dataclasses.replace(result, success=True) if len(calls) == 1 else result

    monkeypatch.setattr(rollout, "run_episode", first_succeeds)
    out = tmp_path / "self"
    cfg = ImproveConfig(policy=run, out=out, rounds=1, episodes=2, gate="none", epochs=1, progress=False)
    tuned, lines = self_labelled_run(cfg, run, out)
    assert [line["stored"] for line in lines] == [True, False] and all(line["operator_steps"] == 0 for line in lines)
    store = DemoStore.open(out / "data.zarr")
    table = store.episodes_table()
    assert (table["source"] == "policy").sum() == 1 and store.failed_table()["source"].tolist() == ["policy"]
    assert (tuned / "best" / "model.safetensors").is_file()
    assert json.loads((tuned / "train_config.json").read_text())["policy"]["pose_head"] == "input"
    assert self_labelled_run(dataclasses.replace(cfg, resume=True), run, out)[1] == lines  # resumed, not re-run

    # --recover spiral: the failed rollout is labelled where the spiral then finds the socket
    with pytest.raises(ValueError, match="--recover spiral: only with --gate none"):
        ImproveConfig(policy=run, out=tmp_path / "z", recover="spiral").check()
    calls.clear()
    found = tmp_path / "found"
    cfg = dataclasses.replace(cfg, out=found, recover="spiral")
    _, lines = self_labelled_run(cfg, run, found)
    assert [line["socket_found"] for line in lines] == [False, True]  # the spiral inserts D under ideal
    assert [line["stored"] for line in lines] == [True, True]
    store = DemoStore.open(found / "data.zarr")
    table = store.episodes_table()
    assert table["source"][-2:].tolist() == ["policy", "policy"] and table["success"][-2:].tolist() == [True, False]
    socket = store.step_data("socket_pose")
    last = store.episode_slice(store.n_episodes - 1)
    assert np.isnan(socket[:last.start]).all() and np.isfinite(socket[last]).all()
    np.testing.assert_allclose(socket[last.stop - 1], calls[-1].info["tcp_pose"], atol=1e-6)  # the spiral's end
    from connector_bc.data.dataset import DemoDataset, SamplerConfig
    from connector_bc.data.validate import validate_store

    assert validate_store(found / "data.zarr").ok  # a failed rollout is no action label, so no problem
    labelled = DemoDataset(store, "train", SamplerConfig(history=2, horizon=2, hindsight=True))
    rows = [i for i in range(len(labelled)) if labelled.sample_location(i)[0] == store.n_episodes - 1]
    assert rows and all(bool(labelled[i]["pose.mask"]) and not labelled[i]["action.mask"].any() for i in rows)
