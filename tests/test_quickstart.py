"""The quickstart's demo set is the default's (issue 37): Table IV's 300 car-door demos, the same
store the `cpu` scale's Table IV collects."""

import dataclasses
from pathlib import Path

import tyro

from connector_bc.demos.commands import CollectArgs
from connector_bc.demos.planner import parse_grid
from connector_bc.experiments.scales import get_scale
from connector_bc.experiments.studies import STUDIES
from connector_bc.quickstart import quickstart_demos


def test_the_quickstart_collects_the_cpu_scales_table_iv_set_of_300_demos():
    spec = quickstart_demos("hardware", 0)
    args = tyro.cli(CollectArgs, args=spec.collect_argv(Path("q.zarr"))[1:])
    cpu = get_scale("cpu")
    assert (args.connector, args.grid, args.val) == ("car_door", cpu.connectors_grid, cpu.connectors_val)
    assert (spec.grid, spec.val) == (cpu.grid_300, cpu.val_300) == ("3,10,10", 30)
    assert parse_grid(args.grid) == (3, 10, 10)
    # the same store as Table IV's car-door cells under hardware, at the quickstart's seed
    table = STUDIES["connectors"].stages[0](cpu.with_overrides(realism="hardware"), {"derived": {}})
    assert spec in {e.cell.data for e in table if e.role["row"] == "car_door"}
    assert (args.demonstrator, args.realism, args.image_size) == ("human-like-2", "hardware", 96)
    assert quickstart_demos("hardware", 3).seed == 3
    assert not any("Table IV" in r for r in cpu.reductions)  # the paper's 300 demos, no longer a reduction


def test_table_iv_at_100_fresh_poses_is_the_budgets_300_demo_row_cell_for_cell():
    """`study connectors --trials 100 --realism hardware` reuses the error budget's `300 demos`
    cells: fresh poses are drawn per seed, so the larger J keeps the 30-pose store and its key."""
    cpu = get_scale("cpu").with_overrides(realism="hardware")
    table = {(e.role["row"], e.cell.seed): e.cell
             for e in STUDIES["connectors"].stages[0](cpu.with_overrides(trials=100), {"derived": {}})}
    budget = {(e.role["connector"], e.cell.seed): e.cell for e in STUDIES["budget"].stages[0](cpu, {"derived": {}})
              if e.role.get("row") == "300 demos" and e.cell.kind == "bc"}
    assert set(table) == set(budget) and all(table[k].key == budget[k].key for k in table)
    # a fresh Table IV store is named by the new default's grid, never a 108-demo store's name
    assert {c.data.name.split("-")[2] for c in table.values()} == {"3x10x10"}
    stored = STUDIES["connectors"].stages[0](dataclasses.replace(cpu, eval_poses="stored", trials=100), {"derived": {}})
    assert {e.cell.data.test for e in stored} == {100}  # stored poses: the store holds J of them
