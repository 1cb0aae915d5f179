"""Real cells at the tiny scale: collect, train, evaluate in worker processes (local pool and Ray)."""

import json

import pytest

from connector_bc.cli import main
from connector_bc.experiments.cells import Paths, cell_from_config, load_results
from connector_bc.experiments.scales import SCALES
from connector_bc.experiments.studies import run_studies


@pytest.mark.slow
def test_tiny_local_study_of_two_cells_then_a_rerun_that_runs_none(tmp_path, capsys):
    out = tmp_path / "study"
    argv = ["study", "sensor", "--scale", "tiny", "--out", str(out), "--work", str(tmp_path / "work")]
    assert main(argv) == 0
    results = load_results(out)
    assert len(results) == 2  # feedforward and lstm, one seed
    for r in results.values():
        assert r["eval"]["trials"] == 2 and 0 <= r["eval"]["success_rate"] <= 1
        assert r["n_params"] > 0 and r["train"]["min_val_mse"] > 0 and r["latency_ms"]["max"] > 0
        assert r["eval"]["poses"] == "fresh poses, seed 1000" and r["timing"]["train_s"] > 0  # issue 39's default
        run_key = cell_from_config(r["config"]).run_key  # the run folder leaves the test poses out of its key
        assert (tmp_path / "work" / "runs" / run_key / "best" / "model.safetensors").is_file()
    datasets = list((tmp_path / "work" / "datasets").glob("*.zarr"))
    assert len(datasets) == 1 and not list((tmp_path / "work" / "datasets").glob("*.partial.zarr"))
    assert (out / "report" / "sensor.md").is_file() and (out / "report" / "index.html").is_file()
    assert not (out / "runs").exists()  # --work keeps OUT small
    capsys.readouterr()
    assert main(argv) == 0
    assert "0 cells run, 2 reused" in capsys.readouterr().out


@pytest.mark.slow
def test_tiny_execution_study_trains_once_per_seed_and_evaluates_every_mode(tmp_path):
    out, work = tmp_path / "study", tmp_path / "work"
    assert main(["study", "execution", "--scale", "tiny", "--out", str(out), "--work", str(work)]) == 0
    results = load_results(out)
    assert len(results) == 4 * 2  # first, n:2, n:5, ensemble on the tiny car door and D, one seed
    trained = {p.parent.parent.name for p in (work / "runs").glob("*/best/model.safetensors")}
    firsts = {cell_from_config(r["config"]).run_key for r in results.values() if "execution" not in r["config"]}
    assert trained == firsts and len(firsts) == 2  # the other modes evaluated the first cells' runs
    assert {r["config"].get("execution", "first") for r in results.values()} == {"first", "n:2", "n:5", "ensemble:0.01"}
    assert all(r["eval"]["trials"] == 2 for r in results.values())
    assert (out / "report" / "execution.md").is_file()


@pytest.mark.slow
def test_two_cell_study_on_a_local_ray_instance(tmp_path):
    import ray  # pinned: a broken install must fail
    from connector_bc.experiments.backends import RayBackend

    backend = RayBackend(cpus_per_cell=1, init_kwargs={"num_cpus": 2, "include_dashboard": False,
                                                       "log_to_driver": False})
    try:
        summary = run_studies("sensor", SCALES["tiny"], Paths(tmp_path), backend)
    finally:
        ray.shutdown()
    assert summary["ran"] == 2 and not summary["failed"]
    manifest = json.loads((tmp_path / "studies" / "sensor.json").read_text())
    assert manifest["complete"] and manifest["backend"].startswith("ray")
    assert {r["config"]["sensor"] for r in load_results(tmp_path).values()} == {"feedforward", "lstm"}


@pytest.mark.slow
def test_tiny_budget_study_pairs_every_row_and_teacher_on_fresh_poses(tmp_path):
    """Issue 36: budget cells run in tiny; each BC row and each teacher of a seed run on the same
    fresh poses, so the report pairs them (McNemar) and draws the perception curve."""
    out, work = tmp_path / "study", tmp_path / "work"
    rows = "reference,own motion,oracle exact"
    assert main(["study", "budget", "--scale", "tiny", "--rows", rows, "--out", str(out), "--work", str(work)]) == 0
    results = load_results(out)
    bc = [r for r in results.values() if r["kind"] == "bc"]
    teachers = [r for r in results.values() if r["kind"] == "demonstrator"]
    assert sorted(r["config"].get("inputs", "wrench,image") for r in bc) == [
        "wrench,image", "wrench,image,motion", "wrench,image,oracle"]
    assert {r["config"]["data"]["demonstrator"] for r in teachers} == {"human-like-2"}  # the rows' own teacher
    poses = {tuple(tuple(sorted(e["start_pose"].items())) for e in r["eval"]["episodes"]) for r in [*bc, *teachers]}
    assert len(poses) == 1 and all(r["config"].get("eval_poses") == "fresh" for r in bc)
    page = (out / "report" / "budget.md").read_text()
    assert "| D | own motion | motion | human-like-2 |" in page and "Wilson" in page
    assert "(p " in page.split("| D | own motion |")[1].split("\n")[0]  # paired against the reference
    assert (out / "report" / "budget_perception.png").is_file()


@pytest.mark.slow
def test_tiny_two_rows_two_seeds_test_on_fresh_poses_per_seed_paired_across_rows(tmp_path):
    """Issue 39: a study's test poses are drawn per seed, disjoint across seeds and from the
    dataset's own poses, shared by every row of a seed; the report prints the Wilson intervals and
    the paired verdict."""
    from connector_bc.data.store import DemoStore

    out, work = tmp_path / "study", tmp_path / "work"
    assert main(["study", "sensor", "--scale", "tiny", "--seeds", "0,1", "--out", str(out), "--work", str(work)]) == 0
    results = list(load_results(out).values())
    assert len(results) == 4 and all(r["config"]["eval_poses"] == "fresh" for r in results)
    poses = {}
    for r in results:
        poses.setdefault(r["seed"], set()).add(tuple(tuple(sorted(e["start_pose"].items())) for e in r["eval"]["episodes"]))
    assert all(len(sets) == 1 for sets in poses.values())  # shared across the rows of a seed
    seed0, seed1 = (set(next(iter(poses[s]))) for s in (0, 1))
    assert not seed0 & seed1  # disjoint across seeds
    store = DemoStore.open(next((work / "datasets").glob("*.zarr")))
    stored = {tuple(sorted(zip(("dx_mm", "dy_mm", "dz_mm", "dyaw_deg"), p))) for split in store.start_poses().values()
              for p in (split * [1e3, 1e3, 1e3, 57.29577951308232]).tolist()}
    assert not (seed0 | seed1) & stored  # none of the dataset's training, validation or stored test poses
    page = (out / "report" / "sensor.md").read_text()
    assert "95 % CI (pooled)" in page and "Paired verdict, the best two rows on fresh poses per seed" in page
    assert "test poses: fresh per seed" in page
