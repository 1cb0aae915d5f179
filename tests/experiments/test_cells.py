"""Cell keys: stable, config-only, and shared by the studies that ask for the same config."""

import dataclasses
import json
from pathlib import Path

import pytest

from connector_bc.experiments.cells import (BCCell, CellContext, CellTrainConfig, DatasetSpec, Paths, cell_from_config,
                                            stable_hash)
from connector_bc.experiments.scales import SCALES, get_scale
from connector_bc.experiments.studies import STUDIES, bc_cell, car_door_108, car_door_300, stride_baseline

CPU = SCALES["cpu"].with_overrides(eval_poses="stored")  # the golden keys are of the committed, stored-pose cells


def stage_cells(name, scale=CPU, stage=0, state=None):
    return [e.cell for e in STUDIES[name].stages[stage](scale, state or {})]


def test_key_is_stable_and_depends_only_on_the_config():
    cell = bc_cell(CPU, car_door_108(CPU), 0, history=5, horizon=1)
    # a golden value: changing it silently would orphan every committed cell result. The dataset
    # spec's demonstrator field (issue 13) is left out of the key for the default, human-like-1
    assert cell.data.demonstrator == "human-like-1" and cell.data.images == 3 and cell.data.realism == "ideal"
    assert cell.key == stable_hash(cell.config()) == "b0fbe96bacafd701"
    # format 2 (the aliased ideal camera) keeps its key, and no store of it is reused for format 3
    aliased = dataclasses.replace(cell, data=dataclasses.replace(cell.data, images=2))
    assert aliased.key == "311340b1c79b7a5f" and aliased.data.name != cell.data.name
    # the grey-level bug's image format 1 and the ideal profile are left out: old cells keep their keys
    legacy = dataclasses.replace(cell, data=dataclasses.replace(cell.data, images=1))
    assert legacy.key == "e9e1276d8ce04b56"
    assert cell_from_config(json.loads(json.dumps(legacy.config()))).key == legacy.key
    other = dataclasses.replace(legacy, data=dataclasses.replace(legacy.data, demonstrator="human-like-2"))
    assert other.key == "598b223eb8389af6" and other.data.name != legacy.data.name
    hardware = bc_cell(CPU.with_overrides(realism="hardware"), car_door_108(CPU.with_overrides(realism="hardware")),
                       0, history=5, horizon=1)
    assert hardware.data.realism == "hardware" and hardware.data.demonstrator == "human-like-2"
    assert hardware.data.images == 2  # the webcam's pipeline did not change with format 3: its cells keep their keys
    assert hardware.key != cell.key and hardware.data.name != cell.data.name
    assert "--realism" in hardware.data.collect_argv(Path("x.zarr"))
    assert bc_cell(CPU, car_door_108(CPU), 0, history=5, horizon=1).key == cell.key
    assert dataclasses.replace(cell, latency_steps=3).key == cell.key  # a measurement budget, not config
    assert dataclasses.replace(cell, seed=1).key != cell.key
    assert dataclasses.replace(cell, trials=10).key != cell.key
    assert len({c.key for c in stage_cells("sensor")}) == len(stage_cells("sensor"))
    # issue 39: numerics 1 (today's) is out of the key; a bump re-keys, and the config says it
    assert cell.numerics == 1 and "numerics" not in cell.config()
    # issue 39: fresh test poses per seed (the default) re-key, and share the stored cell's training
    fresh = bc_cell(SCALES["cpu"], car_door_108(CPU), 0, history=5, horizon=1)
    assert fresh.eval_poses == "fresh" and fresh.key != cell.key and fresh.run_key == cell.key
    bumped = dataclasses.replace(cell, numerics=2)
    assert bumped.key != cell.key and bumped.config()["numerics"] == 2
    assert cell_from_config(json.loads(json.dumps(bumped.config()))).key == bumped.key
    # issue 38: a frozen or rgb_mean Lite0 re-keys; the defaults are out of the key
    assert "frozen" not in cell.config() and "stem_init" not in cell.config()
    lite0 = dataclasses.replace(cell, vision="efficientnet_lite0", readout=None, pretrained="IMAGENET")
    frozen = dataclasses.replace(lite0, frozen=True)
    assert len({lite0.key, frozen.key, dataclasses.replace(lite0, stem_init="rgb_mean").key}) == 3
    assert cell_from_config(json.loads(json.dumps(frozen.config()))).key == frozen.key
    assert frozen.train_config(Path("d.zarr"), Path("o"), CellContext(Paths(Path("x")))).policy_config().vision.frozen


def test_defaults_are_resolved_so_explicit_and_implicit_configs_share_a_key():
    data = car_door_108(CPU)
    implicit = bc_cell(CPU, data, 0)
    explicit = bc_cell(CPU, data, 0, vision="small_cnn", readout="spatial_softmax", sensor="feedforward",
                       head="feedforward", history=10, horizon=10)
    assert implicit.key == explicit.key
    full = car_door_300(CPU)
    assert bc_cell(CPU, full, 0, max_demos=300).key == bc_cell(CPU, full, 0).key  # m = all demos


def test_cells_are_shared_across_studies():
    sensor = {c.key for c in stage_cells("sensor")}
    heads = {c.key for c in stage_cells("heads")}
    shared = sensor & heads
    assert len(shared) == len(CPU.seeds)  # the feedforward/feedforward row of Tables II and III
    # the h sweep at k = 10 includes the same k = h = 10 cells
    k_sweep = STUDIES["history-horizon"].stages[0](CPU, {})
    from connector_bc.experiments.studies import Entry

    fake = {e.cell.key: {"eval": {"success_rate": e.cell.history / 10, "successes": 0, "trials": 30, "episodes": []},
                         "seed": e.cell.seed} for e in k_sweep}
    h_sweep = STUDIES["history-horizon"].stages[1](CPU, {"entries": [k_sweep], "results": fake, "derived": {}})
    assert shared <= {e.cell.key for e in h_sweep}
    assert all(isinstance(e, Entry) for e in h_sweep)


def test_the_tiny_scale_and_the_datasets():
    tiny = get_scale("tiny")
    cells = stage_cells("sensor", tiny)
    assert {c.data.connector for c in cells} == {"D"} and {c.epochs for c in cells} == {1}
    assert {c.trials for c in cells} == {2} and {c.seed for c in cells} == {0}
    # one dataset per spec: the 108-demo studies share theirs, the demos study has its own
    assert {c.data for c in stage_cells("sensor") + stage_cells("heads") + stage_cells("history-horizon")} == \
        {car_door_108(CPU)}
    assert car_door_108(CPU).name != car_door_300(CPU).name
    assert car_door_108(CPU).collect_argv("X")[:6] == ["collect", "--connector", "car_door", "--setup", "car_door",
                                                       "--grid"]
    with pytest.raises(ValueError, match="known: paper, cpu, tiny"):
        get_scale("huge")


def test_cpu_backbones_and_paper_backbones():
    cpu = stage_cells("backbones")
    assert {(c.vision, c.readout, c.data.image_size) for c in cpu} == {
        ("small_cnn", "spatial_softmax", 96), ("small_cnn", "flatten", 96), ("small_cnn", "gap", 96),
        *((name, None, 64) for name in ("mobilenet_v3_small", "shufflenet_v2_x0_5", "squeezenet1_1", "mnasnet0_5",
                                        "regnet_x_400mf", "resnet18", "efficientnet_lite0"))}
    assert {(c.history, c.horizon) for c in cpu} == {(5, 1)}
    lite0 = {(c.pretrained, c.frozen) for c in cpu if c.vision == "efficientnet_lite0"}
    assert lite0 == {("IMAGENET", True)}  # issue 38: Table I's offline ImageNet row, not from the paper's list
    assert {c.pretrained for c in cpu if c.vision != "efficientnet_lite0"} == {None}
    paper = stage_cells("backbones", SCALES["paper"])
    assert len(paper) == 25 * 3 and {c.data.image_size for c in paper} == {224}
    assert {c.pretrained for c in paper} == {"DEFAULT"}
    assert SCALES["paper"].with_overrides(random_init=True).pretrained is None


def test_config_round_trip_and_train_config_overrides(tmp_path):
    cell = bc_cell(CPU, car_door_108(CPU, 64), 2, vision="small_cnn", readout="gap")
    again = cell_from_config(json.loads(json.dumps(cell.config())))
    assert again.key == cell.key
    base = stride_baseline(car_door_300(CPU), 30)
    assert cell_from_config(base.config()).key == base.key
    from connector_bc.experiments.cells import CellContext, Paths

    cfg = cell.train_config(tmp_path / "d.zarr", tmp_path / "run", CellContext(Paths(tmp_path)))
    assert isinstance(cfg, CellTrainConfig) and cfg.trials == 0 and cfg.resume and not cfg.progress
    policy = cfg.policy_config()
    assert (policy.vision.readout, policy.image_size, policy.history, policy.horizon) == ("gap", 64, 10, 10)


def test_baseline_uses_the_tuned_stride_when_one_ships(tmp_path, monkeypatch):
    tuned = stride_baseline(DatasetSpec("A", "positioning", "3,10,10", 30, 30, 96), 30)
    assert tuned.policy == "stride-tuned" and tuned.tuned_sha
    from connector_bc.baselines import tuning

    # A config tuned under ideal is not the hardware twin's: its own is tuned on the cell it runs on.
    hardware = DatasetSpec("A", "positioning", "3,10,10", 30, 30, 96, realism="hardware")
    assert tuning.tuned_path("stride", "A", "positioning", realism="hardware") != \
        tuning.tuned_path("stride", "A", "positioning")
    assert stride_baseline(hardware, 30).key != tuned.key
    monkeypatch.setattr(tuning, "tuned_path", lambda *names, **profile: tmp_path / "missing.json")
    untuned = stride_baseline(car_door_300(CPU), 30)
    assert untuned.policy == "stride" and untuned.tuned_sha is None
    assert BCCell.kind != type(tuned).kind


def test_a_realism_profile_is_keyed_by_its_values(monkeypatch):
    from connector_bc.sim import realism

    spec = DatasetSpec("car_door", "car_door", "3,6,6", 10, 30, 96, realism="hardware")
    explicit = dataclasses.replace(spec, realism=f"hardware:ft.noise_force={realism.FTFactor().noise_force}")
    other = dataclasses.replace(spec, realism="hardware:ft.noise_force=1.75")
    assert explicit.name == spec.name and other.name != spec.name
    cell = bc_cell(get_scale("tiny"), spec, 0, history=10, horizon=1)
    assert cell_from_config(cell.config()).key == cell.key
    # A new default for `hardware` (a recalibration) gives its cells new keys: none is reused.
    before = cell.key
    changed = realism.PROFILES["hardware"].with_values("ft", noise_force=1.5)
    monkeypatch.setitem(realism.PROFILES, "hardware", changed)
    assert cell.key != before and spec.name != explicit.name


def test_backbones_override_runs_a_subset_and_says_so():
    cpu = SCALES["cpu"]
    subset = cpu.with_overrides(backbones=("small_cnn", "squeezenet1_1"))
    assert [b.label for b in subset.backbone_rows()] == ["small_cnn / spatial_softmax", "small_cnn / flatten",
                                                         "small_cnn / gap", "squeezenet1_1 / 64px"]
    assert "not run: mobilenet_v3_small / 64px" in subset.reductions[-1]
    assert {c.key for c in stage_cells("backbones", subset)} < {c.key for c in stage_cells("backbones", cpu)}
    with pytest.raises(ValueError, match="foo not in the scale's Table I rows; known: small_cnn"):
        cpu.with_overrides(backbones=("foo",))
