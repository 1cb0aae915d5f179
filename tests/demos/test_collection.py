import os
import re
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

from connector_bc.data.store import DemoStore
from connector_bc.data.validate import validate_store
from connector_bc.demos.collection import CollectJob, collect_demos, pending_poses
from fake_env import ConstantController, FakeEnv

HERE = Path(__file__).parent


def _store(tmp_path, train, val=((0.001, 0, 0, 0),)):
    store = DemoStore.create(tmp_path / "s.zarr", image_size=(8, 8))
    store.set_start_poses({"train": np.array(train, float), "val": np.array(val, float), "test": np.zeros((2, 4))}, {})
    return store


def test_collects_train_then_val_and_retries_failures(tmp_path):
    store = _store(tmp_path, [(0.001, 0, 0, 0), (-0.001, 0, 0, 0), (0.002, 0, 0, 0)])
    seeds = []

    def make(seed):
        seeds.append(seed)
        return ConstantController()

    result = collect_demos(store, FakeEnv(), make, CollectJob("car_door", "car_door", "expert", max_attempts=3))
    assert result.recorded == 3 and result.failed == 3 and result.given_up == [("train", 1)]
    table = store.episodes_table()
    assert table["split"].tolist() == ["train", "train", "val"]
    assert table["pose_index"].tolist() == [0, 2, 0]
    failed = store.failed_table()
    assert failed["pose_index"].tolist() == [1, 1, 1] and failed["attempt"].tolist() == [0, 1, 2]
    assert failed["failure"].tolist() == ["jammed"] * 3
    assert len(set(failed["seed"].tolist())) == 3  # a new expert seed per retry
    np.testing.assert_allclose(failed["start_pose"][0], [-0.001, 0, 0, 0])
    assert validate_store(store.path).ok
    # resume: nothing left, the given-up pose is not retried
    work, done, given_up = pending_poses(DemoStore.open(store.path, mode="a"), 3)
    assert work == [] and done == 3 and given_up == [("train", 1)]


def test_stop_keeps_completed_episodes(tmp_path):
    store = _store(tmp_path, [(0.001, 0, 0, 0)] * 4)
    counter = [0]
    stop_after = lambda: counter[0] >= 3  # noqa: E731  (stops during the third attempt)
    result = collect_demos(store, FakeEnv(), lambda s: ConstantController(counter=counter),
                           CollectJob("c", "s", "expert"), should_stop=stop_after)  # fmt: skip
    assert result.stopped and store.n_episodes == 2
    again = DemoStore.open(store.path, mode="a")
    result = collect_demos(again, FakeEnv(), lambda s: ConstantController(), CollectJob("c", "s", "expert"))
    assert result.skipped == 2 and result.recorded == 3
    assert again.episodes_table()["pose_index"].tolist() == [0, 1, 2, 3, 0]


def test_collect_command_with_the_real_env(tmp_path, monkeypatch, capsys):
    import connector_bc.demos.commands as cmd
    out = tmp_path / "demos"
    args = ["--connector", "car_door", "--grid", "1,1,2", "--out", str(out), "--image-size", "16", "--val", "1", "--test", "3"]
    assert cmd.collect(args, prog="collect") == 0
    text = capsys.readouterr().out
    assert re.search(r"train +2 demos, steps mean", text) and re.search(r"val +1 demos", text)
    store = DemoStore.open(out)
    assert store.n_episodes == 3 and store.image_size == (16, 16)
    assert store.start_poses()["test"].shape == (3, 4)
    assert store.planner_config()["grid"] == [1, 1, 2]
    assert store.attrs["realism"] == "hardware" and store.attrs["demonstrator"] == "human-like-2"  # the default
    assert validate_store(out).ok
    assert cmd.collect(args, prog="collect") == 2  # exists without --resume
    assert cmd.collect([*args, "--resume"], prog="collect") == 0
    assert DemoStore.open(out).n_episodes == 3
    assert cmd.collect([*args[:-2], "--test", "4", "--resume"], prog="collect") == 2  # different plan


def _spawn(tmp_path, marker, mark_episode, out):
    args = ["--realism", "ideal", "--connector", "car_door", "--grid", "1,2,2", "--out", str(out), "--image-size", "16", "--val", "1", "--test", "2"]
    env = {**os.environ, "PYTHONPATH": str(HERE) + os.pathsep + os.environ.get("PYTHONPATH", "")}
    return subprocess.Popen([sys.executable, str(HERE / "collect_child.py"), str(marker), str(mark_episode), *args],
                            env=env, stdout=subprocess.PIPE, stderr=subprocess.PIPE)  # fmt: skip


def _wait_for(path: Path, proc, timeout=60.0):
    t0 = time.time()
    while not path.exists():
        if proc.poll() is not None:
            raise AssertionError(f"child exited early: {proc.communicate()}")
        if time.time() - t0 > timeout:
            proc.kill()
            raise AssertionError("child never reached the marked episode")
        time.sleep(0.02)


@pytest.mark.slow
@pytest.mark.parametrize("sig", [signal.SIGINT, signal.SIGTERM, signal.SIGKILL], ids=["SIGINT", "SIGTERM", "SIGKILL"])
def test_killing_collect_mid_episode_leaves_a_valid_store(tmp_path, sig):
    out, marker = tmp_path / "demos", tmp_path / "mid"
    proc = _spawn(tmp_path, marker, 2, out)
    _wait_for(marker, proc)
    proc.send_signal(sig)
    _, err = proc.communicate(timeout=30)
    assert proc.returncode == (-signal.SIGKILL if sig == signal.SIGKILL else 130), err.decode()[-2000:]

    report = validate_store(out)
    assert report.ok, report.problems
    store = DemoStore.open(out)
    assert store.n_episodes + len(store.failed_table()["attempt"]) == 2  # the two attempts before the kill
    table = store.episodes_table()
    for e in range(store.n_episodes):
        ep = store.episode(e)
        assert len(ep["action"]) == table["steps"][e] and np.all(np.diff(ep["time"]) > 0)
        np.testing.assert_allclose(ep["privileged_pose"][0], table["start_pose"][e], atol=1e-4)
    if sig == signal.SIGINT:  # resume finishes the plan (4 train + 1 val) without duplicates
        marker2 = tmp_path / "never"
        args = ["--realism", "ideal", "--connector", "car_door", "--grid", "1,2,2", "--out", str(out), "--image-size", "16", "--val", "1", "--test", "2", "--resume"]
        done = subprocess.run([sys.executable, str(HERE / "collect_child.py"), str(marker2), "-1", *args],
                              env={**os.environ, "PYTHONPATH": str(HERE)}, capture_output=True, timeout=120)  # fmt: skip
        assert done.returncode == 0, done.stderr.decode()[-2000:]
        store = DemoStore.open(out)
        keys = list(zip(store.episodes_table()["split"].tolist(), store.episodes_table()["pose_index"].tolist()))
        assert len(keys) == len(set(keys)) == 5 and validate_store(out).ok


WRITER = """
import sys, numpy as np
from connector_bc.data.synthetic import synthetic_episode
from connector_bc.data.store import DemoStore, EpisodeMeta
store = DemoStore.create(sys.argv[1], image_size=(48, 48))
rng = np.random.default_rng(0)
for i in range(10_000):
    store.add_episode(synthetic_episode(rng, 150, 48, i), EpisodeMeta("c", "s", "expert", "train", i, (0, 0, 0, 0)))
"""


@pytest.mark.slow
def test_sigkill_during_store_writes_leaves_a_valid_store(tmp_path):
    path = tmp_path / "s.zarr"
    proc = subprocess.Popen([sys.executable, "-c", WRITER, str(path)])
    t0 = time.time()
    while time.time() - t0 < 60:
        try:
            if DemoStore.open(path).n_episodes >= 3:
                break
        except Exception:
            pass
        time.sleep(0.05)
    time.sleep(0.013)
    proc.kill()
    proc.wait(timeout=10)
    report = validate_store(path)
    assert report.ok, report.problems
    store = DemoStore.open(path, mode="a")
    n = store.n_episodes
    assert n >= 3 and all(store.episode(i)["privileged_pose"][0, 0] == i for i in range(n))
    assert store.array("data/image").shape[0] == store.n_steps  # tail truncated


def test_an_operator_discard_is_not_an_attempt(tmp_path):
    from connector_bc.demos.recorder import EpisodeAborted

    store = _store(tmp_path, [(0.001, 0, 0, 0)], val=np.zeros((0, 4)))
    calls = [0]

    class DiscardOnce(ConstantController):
        def select_action(self, obs, info):
            calls[0] += 1
            if calls[0] == 2:
                raise EpisodeAborted
            return super().select_action(obs, info)

    result = collect_demos(store, FakeEnv(), lambda s: DiscardOnce(), CollectJob("c", "s", "keyboard", max_attempts=1))
    assert result.recorded == 1 and result.failed == 0 and store.episodes_table()["attempt"].tolist() == [0]


def test_a_hardware_2_store_records_its_profile_and_its_operator_human_like_4(tmp_path, capsys):
    """Issue 37: a fresh store under hardware-2 names the profile (with its values) and the
    demonstrator the profile defaults to."""
    import connector_bc.demos.commands as cmd
    out = tmp_path / "demos"
    args = ["--connector", "D", "--grid", "1,1,1", "--out", str(out), "--image-size", "16", "--val", "0",
            "--test", "1", "--realism", "hardware-2"]
    assert cmd.collect(args, prog="collect") == 0
    store = DemoStore.open(out)
    assert store.attrs["realism"] == "hardware-2" and store.attrs["demonstrator"] == "human-like-4"
    assert store.attrs["realism_profile"]["operator"]["bias_lateral"] == 1.0e-3
