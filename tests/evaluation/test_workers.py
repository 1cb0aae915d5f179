"""``evaluate --workers N`` (issue 20 #4): the per-trial results of N processes equal those of one."""

from __future__ import annotations

import json

import pytest

from connector_bc.cli import main

PER_TRIAL = ("index", "start_pose", "success", "steps", "failure")


def _trials(path) -> list[dict]:
    return [{k: e[k] for k in PER_TRIAL} for e in json.loads(path.read_text())["episodes"]]


@pytest.mark.slow
@pytest.mark.parametrize("policy", ["expert", "blind"])
def test_two_workers_give_the_per_trial_results_of_one(tmp_path, policy):
    """Under `hardware`, the per-episode draws (tracking gains, parts, F/T drift) change the steps,
    so equal results mean every trial saw the env state it sees in the serial loop."""
    results = {}
    for workers in (1, 2):
        out = tmp_path / f"w{workers}.json"
        assert main(["evaluate", "--policy", policy, "--trials", "4", "--seed", "3", "--realism", "hardware",
                     "--workers", str(workers), "--json", str(out)]) == 0
        results[workers] = json.loads(out.read_text())
    assert _trials(tmp_path / "w2.json") == _trials(tmp_path / "w1.json")
    assert results[2]["max_penetration_mm"] == results[1]["max_penetration_mm"]
    assert results[2]["realism"] == results[1]["realism"] == "hardware"


@pytest.mark.slow
def test_the_trials_depend_on_their_env_state_so_the_comparison_above_can_fail(tmp_path):
    """The same start poses under another env seed give other steps: without the per-trial state a
    worker split would show up in the results."""
    import numpy as np

    from connector_bc.connectors import load_connector
    from connector_bc.evaluation.controllers import controller_factory
    from connector_bc.evaluation.runner import evaluate_controller, random_start_poses

    spec = load_connector("car_door")
    poses = random_start_poses(spec, 4, 3)
    steps = [[e["steps"] for e in evaluate_controller(controller_factory("expert"), spec, "car_door", poses,
                                                      seed=seed, progress=False, realism="hardware")["episodes"]]
             for seed in (3, 4)]
    assert not np.array_equal(steps[0], steps[1]), steps


@pytest.mark.slow
def test_a_network_policy_gives_the_same_trials_on_two_workers(tmp_path):
    """A (randomly initialised, seeded) tiny network reads the noisy wrench and the image, so any
    difference in the env's noise stream would change its actions."""
    import torch

    from connector_bc.connectors import load_connector
    from connector_bc.evaluation.parallel import ControllerRecipe
    from connector_bc.evaluation.runner import evaluate_controller, random_start_poses
    from connector_bc.policy.presets import get_preset
    from connector_bc.policy.runtime import BCPolicy, load_policy

    torch.manual_seed(0)
    BCPolicy(get_preset("tiny")).save(tmp_path / "net")
    spec = load_connector("D")
    poses = random_start_poses(spec, 3, 0)
    kw = dict(image_size=32, seed=0, progress=False)
    policy = load_policy(tmp_path / "net")
    one = evaluate_controller(lambda s: policy, spec, "positioning", poses, **kw)
    two = evaluate_controller(ControllerRecipe(str(tmp_path / "net"), "positioning"), spec, "positioning", poses,
                              workers=2, **kw)
    assert [{k: e[k] for k in PER_TRIAL} for e in two["episodes"]] == \
        [{k: e[k] for k in PER_TRIAL} for e in one["episodes"]]
    assert two["max_penetration_mm"] == one["max_penetration_mm"]


@pytest.mark.parametrize(("flags", "expected"), [
    (["--workers", "0"], "--workers 0: must be >= 1"),
    (["--workers", "2", "--video-dir", "{tmp}/v"], "--workers 2: --video-dir needs --workers 1"),
    (["--workers", "2", "--rerun", "{tmp}/e.rrd"], "--workers 2: --rerun needs --workers 1"),
])
def test_workers_errors_are_one_line(tmp_path, capsys, flags, expected):
    argv = ["evaluate", "--policy", "expert", "--trials", "1", *[f.replace("{tmp}", str(tmp_path)) for f in flags]]
    assert main(argv) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and expected in err, err
    assert not (tmp_path / "v").exists() and not (tmp_path / "e.rrd").exists()


@pytest.mark.slow
def test_a_trained_run_gives_the_same_trials_on_two_workers(tmp_path):
    """The `evaluate --policy RUN` path (evaluation/runs.py): a tiny run, trained for one epoch,
    evaluated on its stored test poses; each worker loads the run itself."""
    store, run = tmp_path / "d.zarr", tmp_path / "run"
    assert main(["collect", "--realism", "ideal", "--connector", "D", "--demos", "3", "--val", "1", "--test", "3", "--image-size", "32",
                 "--out", str(store), "--seed", "0"]) == 0
    assert main(["train", "--data", str(store), "--out", str(run), "--preset", "tiny", "--trials", "0",
                 "--no-progress", "--threads", "1"]) == 0
    for workers in (1, 2):
        assert main(["evaluate", "--policy", str(run), "--trials", "3", "--workers", str(workers),
                     "--json", str(tmp_path / f"w{workers}.json")]) == 0
    one, two = (json.loads((tmp_path / f"w{w}.json").read_text())["per_seed"][0] for w in (1, 2))
    assert [{k: e[k] for k in PER_TRIAL} for e in two["episodes"]] == \
        [{k: e[k] for k in PER_TRIAL} for e in one["episodes"]]
    assert two["poses"] == one["poses"] == "dataset test poses"
