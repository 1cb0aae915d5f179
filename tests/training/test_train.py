"""The training loop end to end at the tiny preset: collect, train, evaluate, as CI can afford."""

import json

import numpy as np
import pytest
from safetensors.torch import load_file

from connector_bc.cli import main
from connector_bc.training.config import TrainConfig
from connector_bc.training.trainer import TrainingInterrupted, train_run


@pytest.fixture(scope="module")
def tiny_store(tmp_path_factory):
    out = tmp_path_factory.mktemp("data") / "tiny.zarr"
    rc = main(["collect", "--realism", "ideal", "--connector", "D", "--demos", "3", "--val", "1", "--test", "2", "--image-size", "32",
               "--out", str(out), "--seed", "0"])
    assert rc == 0
    return out


def tiny(tiny_store, out, **kw):
    return TrainConfig(data=tiny_store, out=out, preset="tiny", trials=0, progress=False, threads=1, **kw)


@pytest.mark.slow
def test_collect_train_evaluate_end_to_end(tiny_store, tmp_path):
    run = tmp_path / "run"
    assert main(["train", "--data", str(tiny_store), "--out", str(run), "--preset", "tiny", "--trials", "2",
                 "--no-progress", "--threads", "1"]) == 0
    for name in ("best/config.json", "best/model.safetensors", "last/state.json", "train_log.jsonl",
                 "dataset.json", "loss_curve.png", "evaluation.json"):
        assert (run / name).is_file(), name
    assert any((run / "tensorboard").iterdir())
    record = json.loads((run / "dataset.json").read_text())
    assert record["splits"]["train"] == [0, 1, 2] and len(record["episode_ends_sha256"]) == 64
    result = json.loads((run / "evaluation.json").read_text())
    assert result["trials"] == 2 and 0.0 <= result["mu_sr"] <= 1.0
    assert result["per_seed"][0]["poses"] == "dataset test poses"
    assert "time_ratio_vs_demonstrations" in result
    # the evaluate command accepts the run and writes the same schema
    out_json = tmp_path / "eval.json"
    assert main(["evaluate", "--policy", str(run), "--trials", "2", "--json", str(out_json)]) == 0
    again = json.loads(out_json.read_text())
    assert [e["start_pose"] for e in again["per_seed"][0]["episodes"]] == \
        [e["start_pose"] for e in result["per_seed"][0]["episodes"]]


def test_same_seed_same_weights(tiny_store, tmp_path):
    a = train_run(tiny(tiny_store, tmp_path / "a"), 0, tmp_path / "a")
    b = train_run(tiny(tiny_store, tmp_path / "b"), 0, tmp_path / "b")
    c = train_run(tiny(tiny_store, tmp_path / "c"), 1, tmp_path / "c")
    wa, wb, wc = (load_file(str(tmp_path / n / "best" / "model.safetensors")) for n in "abc")
    assert wa.keys() == wb.keys()
    assert all(np.array_equal(wa[k].numpy(), wb[k].numpy()) for k in wa)
    assert any(not np.array_equal(wa[k].numpy(), wc[k].numpy()) for k in wa)
    losses = [[(e["train_loss"], e["val_mse"]) for e in s["epochs"]] for s in (a, b, c)]
    assert losses[0] == losses[1] != losses[2]


def test_sim_success_selection_keeps_the_epoch_its_scorer_ranks_first(tiny_store, tmp_path):
    """train --select-by sim-success: the trainer takes the rollout scorer from its caller (the
    commands above evaluation pass evaluation/selection.py's), and refuses to run without one."""
    cfg = tiny(tiny_store, tmp_path / "run", epochs=3, select_by="sim-success")
    with pytest.raises(ValueError, match="--select-by sim-success: this caller passed no rollout scorer"):
        train_run(cfg, 0, tmp_path / "run")
    scores = iter([0.2, 0.9, 0.5])
    seen_modes = []

    def scorer(policy, store, setup, connector, seed):
        seen_modes.append(policy.training)
        return next(scores)

    summary = train_run(cfg, 0, tmp_path / "run", sim_success=scorer)
    assert summary["best_epoch"] == 2 and summary["val_success"] == 0.9 and seen_modes == [False] * 3


def test_the_probe_scores_all_validation_frames_and_the_approach_apart(tiny_store, tmp_path):
    from connector_bc.data.store import DemoStore
    from connector_bc.evaluation.probe import APPROACH_HEIGHT, POSE_AXES, probe_run

    train_run(tiny(tiny_store, tmp_path / "run"), 0, tmp_path / "run")
    result = probe_run(tmp_path / "run", max_samples=200)
    store = DemoStore.open(tiny_store)
    val = store.split_indices("val")
    heights = np.concatenate([store.episode(int(e), ("privileged_pose",))["privileged_pose"][:, 2] for e in val])
    assert result["samples"]["val"] == len(heights)  # every validation frame (fewer than max_samples)
    assert 0 < result["approach_frames_val"] == int((heights > APPROACH_HEIGHT).sum()) < len(heights)
    for probes in (result["probes"], result["probes_approach"]):
        assert set(probes) == {"vision", "sensor", "both"}
        assert all(np.isfinite(probes["both"]["rmse"][a]) for a in POSE_AXES)
    assert result["probes_approach"]["vision"]["rmse"] != result["probes"]["vision"]["rmse"]


def test_interrupt_leaves_a_resumable_state_that_continues_exactly(tiny_store, tmp_path, monkeypatch):
    import connector_bc.training.trainer as trainer

    reference = train_run(tiny(tiny_store, tmp_path / "ref", epochs=2), 0, tmp_path / "ref")
    calls = {"n": 0}
    original = trainer._collate

    def interrupt_on_third_batch_of_epoch_two(samples):
        if len(samples) > 8:  # a validation batch (64), not a training batch
            return original(samples)
        calls["n"] += 1
        if calls["n"] == _batches(tiny_store) + 3:  # the third batch of the second epoch
            raise KeyboardInterrupt
        return original(samples)

    monkeypatch.setattr(trainer, "_collate", interrupt_on_third_batch_of_epoch_two)
    with pytest.raises(TrainingInterrupted, match="--resume"):
        train_run(tiny(tiny_store, tmp_path / "run", epochs=2), 0, tmp_path / "run")
    state = json.loads((tmp_path / "run" / "last" / "state.json").read_text())
    assert state["epoch"] == 1 and state["batch"] == 2 and not state["complete"]
    monkeypatch.setattr(trainer, "_collate", original)
    resumed = train_run(tiny(tiny_store, tmp_path / "run", epochs=2, resume=True), 0, tmp_path / "run")
    ref_w = load_file(str(tmp_path / "ref" / "last" / "model.safetensors"))
    res_w = load_file(str(tmp_path / "run" / "last" / "model.safetensors"))
    assert all(np.allclose(ref_w[k].numpy(), res_w[k].numpy(), atol=1e-6) for k in ref_w)
    assert resumed["epochs"][-1]["val_mse"] == pytest.approx(reference["epochs"][-1]["val_mse"], rel=1e-5)


def _batches(store) -> int:
    from connector_bc.data.dataset import DemoDataset, SamplerConfig

    n = len(DemoDataset(store, "train", SamplerConfig(history=2, horizon=2)))
    return -(-n // 8)


def test_image_size_mismatch_is_refused_with_both_sizes_and_the_fix(tiny_store, tmp_path):
    cfg = TrainConfig(data=tiny_store, out=tmp_path / "r", preset="cpu", trials=0, progress=False)
    with pytest.raises(ValueError) as err:
        train_run(cfg, 0, tmp_path / "r")
    message = str(err.value)
    assert "32x32" in message and "96x96" in message and "--image-size 96" in message


def test_an_existing_run_is_not_overwritten(tiny_store, tmp_path):
    train_run(tiny(tiny_store, tmp_path / "r"), 0, tmp_path / "r")
    with pytest.raises(FileExistsError, match="--resume"):
        train_run(tiny(tiny_store, tmp_path / "r"), 0, tmp_path / "r")


def test_bad_seed_list_names_the_flag():
    with pytest.raises(ValueError, match="--seeds"):
        TrainConfig(data=None, out=None, seeds="0,a").seed_list()


def test_evaluate_sets_the_torch_threads_and_refuses_zero(capsys):
    import torch

    before = torch.get_num_threads()
    try:
        assert main(["evaluate", "--policy", "blind", "--connector", "D", "--trials", "1", "--threads", "1"]) == 0
        assert torch.get_num_threads() == 1
    finally:
        torch.set_num_threads(before)
    capsys.readouterr()
    assert main(["evaluate", "--policy", "blind", "--trials", "1", "--threads", "0"]) == 2  # a user error (issue 39)
    assert "--threads 0: must be >= 1" in capsys.readouterr().err


def test_collect_takes_the_image_size_from_a_preset(tmp_path):
    from connector_bc.data.store import DemoStore

    out = tmp_path / "p.zarr"
    assert main(["collect", "--realism", "ideal", "--connector", "D", "--demos", "1", "--val", "1", "--test", "1", "--preset", "tiny",
                 "--out", str(out)]) == 0
    assert DemoStore.open(out).image_size == (32, 32)
    assert main(["collect", "--realism", "ideal", "--connector", "D", "--demos", "1", "--preset", "tiny", "--image-size", "64",
                 "--out", str(tmp_path / "q.zarr")]) == 2


@pytest.fixture(scope="module")
def other_store(tmp_path_factory):
    out = tmp_path_factory.mktemp("data") / "other.zarr"
    assert main(["collect", "--realism", "ideal", "--connector", "D", "--demos", "2", "--val", "1", "--test", "1", "--image-size", "32",
                 "--out", str(out), "--seed", "5"]) == 0
    return out


def test_resume_refuses_other_data_and_other_settings_and_extends(tiny_store, other_store, tmp_path):
    """Issue 19 #5: `train --data B --lr 0.05 --resume` trained on B with the old lr and rewrote
    dataset.json to name only B."""
    from connector_bc.training.trainer import ResumeMismatch

    out = tmp_path / "run"
    first = train_run(tiny(tiny_store, out), 0, out)
    assert len(first["epochs"]) == 1
    with pytest.raises(ResumeMismatch, match="other data"):
        train_run(tiny(other_store, out, resume=True), 0, out)
    assert json.loads((out / "dataset.json").read_text())["path"] == str(tiny_store.resolve())  # untouched
    with pytest.raises(ResumeMismatch, match="lr"):
        train_run(tiny(tiny_store, out, resume=True, lr=0.05), 0, out)
    extended = train_run(tiny(tiny_store, out, resume=True, epochs=2), 0, out)  # --resume --epochs 2
    assert [e["epoch"] for e in extended["epochs"]] == [1, 2]
    with pytest.raises(ResumeMismatch, match="epochs"):
        train_run(tiny(tiny_store, out, resume=True, epochs=1), 0, out)


@pytest.mark.slow
def test_a_users_own_connector_runs_end_to_end_from_the_embedded_spec(tmp_path):
    """Issue 19 #6: a store collected from a user's spec file could be trained, but not evaluated
    (`unknown connector 'E_x'`): the store and the run now carry the spec itself."""
    from importlib import resources

    text = (resources.files("connector_bc.connectors") / "specs" / "D.toml").read_text()
    spec_file = tmp_path / "my.toml"
    spec_file.write_text(text.replace('name = "D"', 'name = "E_x"'))
    store, run = tmp_path / "e.zarr", tmp_path / "run"
    assert main(["collect", "--realism", "ideal", "--connector", str(spec_file), "--setup", "positioning", "--demos", "1", "--val", "1",
                 "--test", "1", "--preset", "tiny", "--out", str(store)]) == 0
    spec_file.unlink()  # the run must not need the file any more
    assert main(["train", "--data", str(store), "--out", str(run), "--preset", "tiny", "--trials", "1",
                 "--no-progress"]) == 0
    assert main(["evaluate", "--policy", str(run), "--trials", "1"]) == 0
    assert main(["evaluate", "--policy", str(run), "--trials", "1", "--execution", "chunk:2"]) == 0
    assert main(["evaluate", "--policy", str(run), "--trials", "1", "--execution", "chunk:9"]) == 2  # > h
    assert main(["evaluate", "--policy", str(run), "--trials", "1", "--connector", "D"]) == 2  # another spec
    assert main(["evaluate", "--policy", str(run), "--trials", "1", "--connector", "D", "--other-connector"]) == 0


def test_a_corrupted_last_state_refuses_to_resume(tiny_store, tmp_path):
    """Issue 19 #5: `last/` gets the same integrity hash as `best/`."""
    from connector_bc.policy.checkpoint import CheckpointError

    out = tmp_path / "run"
    train_run(tiny(tiny_store, out), 0, out)
    weights = out / "last" / "model.safetensors"
    data = bytearray(weights.read_bytes())
    data[-10] ^= 0xFF
    weights.write_bytes(bytes(data))
    with pytest.raises(CheckpointError, match="last/model.safetensors is corrupted"):
        train_run(tiny(tiny_store, out, resume=True, epochs=2), 0, out)


@pytest.mark.slow
@pytest.mark.parametrize(("policy", "execute", "extra"), [
    ("act", "ensemble", ["--act-image-encoder", "per_frame"]),
    ("diffusion", "n:4", ["--inference-steps", "2"]),
])
def test_tiny_train_and_evaluate_act_and_diffusion(tiny_store, tmp_path, policy, execute, extra):
    """train --policy act|diffusion at the tiny preset, then evaluate --execute through the same run loop."""
    run = tmp_path / policy
    assert main(["train", "--data", str(tiny_store), "--out", str(run), "--preset", "tiny", "--policy", policy,
                 "--trials", "0", "--no-progress", "--threads", "1", *extra]) == 0
    doc = json.loads((run / "best" / "config.json").read_text())
    assert doc["config"]["kind"] == policy
    out_json = tmp_path / "eval.json"
    assert main(["evaluate", "--policy", str(run), "--trials", "1", "--execute", execute, "--json", str(out_json)]) == 0
    result = json.loads(out_json.read_text())
    from connector_bc.policy.execution import ExecutionConfig

    assert result["execution"] == result["per_seed"][0]["execution"] == ExecutionConfig.parse(execute).label()
    assert result["trials"] == 1
    assert main(["train", "--data", str(tiny_store), "--out", str(tmp_path / "bad"), "--preset", "tiny",
                 "--policy", policy, "--head", "feedforward"]) == 2  # a bc-only flag, one-line error
