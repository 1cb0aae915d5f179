"""The paper's studies (§IV) as sets of cells, and the runner that executes only the missing ones.

A study is a list of stages. A stage maps (scale, the studies's results so far) to entries: a
cell plus its role in the study's table or figure (row, curve, x). Only ``history-horizon`` has two
stages (the h sweep runs at the best k of the k sweep). :func:`run_studies` runs the stages of
several studies round by round, each round as one batch of distinct cells on the backend, and
writes a manifest per study (``OUT/studies/<name>.json``) that the report reads.

| study            | paper     | cells (cpu scale, 3 seeds)                                              |
|------------------|-----------|-------------------------------------------------------------------------|
| backbones        | Table I   | 4 backbones x 3 = 12 (paper scale: 25 x 3 = 75), k = 5, h = 1, 108 demos |
| history-horizon  | Fig. 3    | k in {1,3,5,7,10} at h = 1, then h in {1,3,5,7,10} at the best k: 27    |
| sensor           | Table II  | 4 sensor backbones x 3 = 12, k = h = 10                                   |
| heads            | Table III | 3 heads x 3 = 9 (the feedforward row is the sensor study's)              |
| demos            | Fig. 4    | m in {10,25,50,75,100,200,300} x 3 = 21 on one 300-demo set, + stride    |
| connectors       | Table IV  | (A-D + car door) x 3 = 15; A-D in the positioning setup; 300 demos (cpu: 108 until issue 37) |
| mse-vs-success   | §V        | none: a scatter over every cell run so far                               |
| policies         | issue 18  | 4 policies x 2 connectors x 3 = 24, then m in {10,25,50} for the best two: 36 (54 with a third; :func:`demos_curve_rows`) |
| execution        | issue 18  | 4 modes x 2 connectors x 3 = 24 evaluations of 6 trainings (Table IV's)  |
| paper            | all       | the union                                                                |
"""

from __future__ import annotations

import dataclasses
import functools
import hashlib
import json
import math
import sys
import time
from collections import Counter
from collections.abc import Callable, Iterable, Mapping, Sequence
from dataclasses import dataclass
from fnmatch import fnmatchcase as fnmatch
from pathlib import Path
from typing import Any

import numpy as np

from connector_bc.experiments.cells import (
    BaselineCell, BCCell, Cell, CellContext, DatasetSpec, Paths, cell_from_config, load_result, write_json_atomic,
)  # fmt: skip
from connector_bc.experiments.scales import Scale

CAR_DOOR_SETUP = "car_door"
POSITIONING_SETUP = "positioning"


@dataclass(frozen=True)
class Entry:
    """One cell in a study, with its place in the table or figure (``role``: row, curve, x ...)."""

    cell: Cell
    role: dict[str, Any]

    @functools.cached_property
    def key(self) -> str:
        """The cell's key, hashed once: the manifest lists every entry's key after each finished cell
        (a budget round of 250 entries spent a second a cell on it), and no profile changes mid-run."""
        return self.cell.key

    def to_dict(self) -> dict[str, Any]:
        return {"key": self.key, "seed": self.cell.seed, "role": self.role}


Stage = Callable[[Scale, Mapping[str, Any]], list[Entry]]
"""(scale, the study's state: derived values and the results of earlier stages) -> entries."""


@dataclass(frozen=True)
class Study:
    name: str
    title: str
    source: str
    """The key of the paper's values in paper_values.toml (table_1, figure_3, ...)."""
    stages: tuple[Stage, ...]


# --- building cells -----------------------------------------------------------------------------


def grid_size(grid: str) -> int:
    return math.prod(int(p) for p in grid.split(","))


def dataset(scale: Scale, connector: str, setup: str, grid: str, val: int, image_size: int | None = None,
            trials: int | None = None) -> DatasetSpec:
    from connector_bc.demos.demonstrators import default_demonstrator
    from connector_bc.sim.realism import resolve_realism
    from connector_bc.sim.webcam import image_format

    profile = resolve_realism(scale.realism)
    return DatasetSpec(connector=connector, setup=setup, grid=grid, val=val,
                       test=max(scale.test_poses, trials or scale.trials),
                       image_size=image_size or scale.image_size, realism=scale.realism,
                       demonstrator=default_demonstrator(profile), images=image_format(profile.camera.enabled))


def car_door_108(scale: Scale, image_size: int | None = None) -> DatasetSpec:
    return dataset(scale, scale.car_door, CAR_DOOR_SETUP, scale.grid_108, scale.val_108, image_size)


def car_door_300(scale: Scale) -> DatasetSpec:
    return dataset(scale, scale.car_door, CAR_DOOR_SETUP, scale.grid_300, scale.val_300)


def bc_cell(scale: Scale, data: DatasetSpec, seed: int, *, vision: str | None = None, readout: str | None = None,
            sensor: str | None = None, head: str | None = None, history: int | None = None,
            horizon: int | None = None, max_demos: int | None = None) -> BCCell:
    """A BC cell with every field resolved against the scale and its preset, so that equal configs
    get equal keys whichever study builds them."""
    from connector_bc.policy.presets import get_preset
    from connector_bc.policy.vision import vision_spec

    preset = get_preset(scale.preset)
    vision = vision or scale.vision or preset.vision.name
    custom = vision_spec(vision).kind == "custom"
    if max_demos is not None and max_demos >= grid_size(data.grid):
        max_demos = None  # all of them
    return BCCell(
        data=data, seed=seed, trials=scale.trials, preset=scale.preset, vision=vision,
        readout=(readout or preset.vision.readout) if custom else None,
        pretrained=None if custom else scale.pretrained,
        sensor=sensor or preset.sensor.name, head=head or preset.head.name,
        history=history or preset.history, horizon=horizon or preset.horizon, epochs=scale.epochs,
        max_demos=max_demos, select_by=scale.select_by, latency_steps=scale.latency_steps,
        eval_poses=scale.eval_poses,
    )  # fmt: skip


def stride_baseline(data: DatasetSpec, trials: int) -> BaselineCell:
    """The tuned stride search of (connector, setup, the data's profile) when a tuned config ships,
    else the default stride search. The cell key holds the tuned file's hash, so a re-tuning makes a
    new cell."""
    from connector_bc.baselines.tuning import tuned_path

    path = tuned_path("stride", data.connector, data.setup, realism=data.realism)
    if path.is_file():
        return BaselineCell(data=data, policy="stride-tuned", trials=trials,
                            tuned_sha=hashlib.sha256(path.read_bytes()).hexdigest()[:16])
    return BaselineCell(data=data, policy="stride", trials=trials)


# --- summaries shared by the stages and the report ---------------------------------------------


def pooled_interval(results: Sequence[Mapping[str, Any]]) -> tuple[float, float]:
    """The 95 % Wilson interval (percent) of the seeds' pooled successes over their pooled trials."""
    from connector_bc.evaluation.stats import wilson

    low, high = wilson(sum(r["eval"]["successes"] for r in results), sum(r["eval"]["trials"] for r in results))
    return (100.0 * low, 100.0 * high)


def summarize(results: Sequence[Mapping[str, Any]]) -> dict[str, Any]:
    """Per-group numbers over seeds, success rates in percent: mu/sigma (sample std) as the paper,
    min/median/max (Fig. 4), the lowest validation MSE across seeds (Table I), the parameter count,
    the worst-case latency, and mean steps of successful BC trials and of the demonstrations."""
    results = [r for r in results if r is not None]
    if not results:
        return {"n": 0}
    rates = np.array([100.0 * r["eval"]["success_rate"] for r in results])
    steps = [e["steps"] for r in results for e in r["eval"]["episodes"] if e["success"]]
    demo = [r["eval"]["mean_steps_demonstrations"] for r in results if r["eval"].get("mean_steps_demonstrations")]
    out: dict[str, Any] = {
        "n": len(results), "seeds": sorted(r["seed"] for r in results),
        "mu_sr": float(rates.mean()), "sigma_sr": float(rates.std(ddof=1)) if len(rates) > 1 else 0.0,
        "min_sr": float(rates.min()), "median_sr": float(np.median(rates)), "max_sr": float(rates.max()),
        "successes": sum(r["eval"]["successes"] for r in results), "trials": sum(r["eval"]["trials"] for r in results),
        "ci95": pooled_interval(results),
        "mean_steps_bc": float(np.mean(steps)) if steps else None,
        "mean_steps_demos": float(np.mean(demo)) if demo else None,
    }  # fmt: skip
    if "train" in results[0]:
        out["mse"] = min(r["train"]["min_val_mse"] for r in results)
        out["mse_selected_mean"] = float(np.mean([r["train"]["val_mse"] for r in results]))
        out["n_params"] = results[0]["n_params"]
        out["t_inf_max_ms"] = max(r["latency_ms"]["max"] for r in results)
        out["latency_device"] = results[0]["latency_ms"]["device"]
        out["seconds_per_epoch"] = float(np.mean([r["timing"]["seconds_per_epoch"] for r in results]))
        out["seconds_per_cell"] = float(np.mean([r["timing"]["total_s"] for r in results]))
        out["best_epochs"] = [r["train"].get("best_epoch") for r in sorted(results, key=lambda r: r["seed"])]
    return out


def group_results(entries: Iterable[Mapping[str, Any]], results: Mapping[str, Any], by: Sequence[str]
                  ) -> dict[tuple, list[dict[str, Any]]]:
    """Results of manifest entries grouped by the role fields ``by`` (missing cells left out). A
    cell that two stages list (the policies study's m = 108 cells are its table's and its curves')
    counts once in a group."""
    groups: dict[tuple, list[dict[str, Any]]] = {}
    seen: set[tuple] = set()
    for entry in entries:
        key = tuple(entry["role"].get(f) for f in by)
        groups.setdefault(key, [])
        if (key, entry["key"]) not in seen and (r := results.get(entry["key"])) is not None:
            seen.add((key, entry["key"]))
            groups[key].append(r)
    return groups


def best_history(entries: Sequence[Entry], results: Mapping[str, Any], seeds: Sequence[int]) -> int | None:
    """The k with the highest mu_SR over the k sweep; ties go to the larger k (the paper's reading:
    longer histories help). None until every cell of the sweep is done."""
    groups = group_results([e.to_dict() for e in entries], results, ("x",))
    if not groups or any(len(v) < len(seeds) for v in groups.values()):
        return None
    scored = [(summarize(v)["mu_sr"], k) for (k,), v in groups.items()]
    return max(scored)[1]


# --- the studies ---------------------------------------------------------------------------------


def _backbones(scale: Scale, state: Mapping[str, Any]) -> list[Entry]:
    entries = []
    for b in scale.backbone_rows():
        data = car_door_108(scale, b.image_size)
        for seed in scale.seeds:
            cell = bc_cell(scale, data, seed, vision=b.vision, readout=b.readout, history=5, horizon=1)
            if b.pretrained or b.frozen:
                cell = dataclasses.replace(cell, readout=None, pretrained=b.pretrained, frozen=b.frozen)
            entries.append(Entry(cell, {"row": b.label, "vision": b.vision, "readout": cell.readout,
                                        "image_size": data.image_size}))
    return entries


def _history_sweep(scale: Scale, state: Mapping[str, Any]) -> list[Entry]:
    data = car_door_108(scale)
    return [Entry(bc_cell(scale, data, seed, history=k, horizon=1), {"curve": "history", "x": k, "h": 1})
            for k in scale.history_values for seed in scale.seeds]


def _horizon_sweep(scale: Scale, state: Mapping[str, Any]) -> list[Entry]:
    best_k = best_history(state["entries"][0], state["results"], scale.seeds)
    if best_k is None:
        raise StageBlocked("the k sweep is incomplete, so the best k is not known yet")
    state["derived"]["best_k"] = best_k
    data = car_door_108(scale)
    return [Entry(bc_cell(scale, data, seed, history=best_k, horizon=h), {"curve": "horizon", "x": h, "k": best_k})
            for h in scale.horizon_values for seed in scale.seeds]


def _sensor(scale: Scale, state: Mapping[str, Any]) -> list[Entry]:
    data = car_door_108(scale)
    return [Entry(bc_cell(scale, data, seed, sensor=s, history=10, horizon=10), {"row": s})
            for s in scale.sensors for seed in scale.seeds]


def _heads(scale: Scale, state: Mapping[str, Any]) -> list[Entry]:
    data = car_door_108(scale)
    return [Entry(bc_cell(scale, data, seed, head=h, history=10, horizon=10), {"row": h})
            for h in scale.heads for seed in scale.seeds]


def _demos(scale: Scale, state: Mapping[str, Any]) -> list[Entry]:
    data = car_door_300(scale)
    entries = [Entry(bc_cell(scale, data, seed, history=10, horizon=10, max_demos=m), {"x": m})
               for m in scale.demo_counts for seed in scale.seeds]
    baseline = stride_baseline(data, scale.trials)
    entries.append(Entry(baseline, {"baseline": baseline.policy}))
    return entries


def _connectors(scale: Scale, state: Mapping[str, Any]) -> list[Entry]:
    """A-D in the positioning setup, and the car door in its own setup as the reference row (the
    paper's Table IV has A-D only; its car-door number is the 108-demo headline of §IV)."""
    # Smallest tolerance first (D before A): its cells answer the open question soonest. The report
    # orders the rows as the paper does.
    rows = [(c, POSITIONING_SETUP) for c in reversed(scale.connectors) if c != scale.car_door]
    rows.append((scale.car_door, CAR_DOOR_SETUP))
    entries = []
    # Fresh poses are drawn per seed, not read from the store, so a larger J keeps the store (and its
    # key): `--trials 100` gives the error budget's cells, which evaluate 100 fresh poses a seed.
    stored = scale.test_poses if scale.eval_poses == "fresh" else None
    for c, setup in rows:
        data = dataset(scale, c, setup, scale.connectors_grid, scale.connectors_val, trials=stored)
        entries += [Entry(bc_cell(scale, data, seed, history=10, horizon=10), {"row": c}) for seed in scale.seeds]
    return entries


def _row_names(role: Mapping[str, Any]) -> list[str] | None:
    """What ``--rows`` matches: a table's row label, a curve's x (the demos study's m, so that
    ``--rows 10,25`` runs its cheap points first), or the rows a budget teacher serves (its own
    run is needed only beside one of them) and its own name (``--rows spiral``: the blind search on
    every connector's poses, without its BC rows); None (a baseline) is always run."""
    if "rows" in role:
        return [str(r) for r in (*role["rows"], *([role["teacher"]] if "teacher" in role else []))]
    name = role.get("row", role.get("x"))
    return None if name is None else [str(name)]


def _wanted(role: Mapping[str, Any], patterns: Sequence[str]) -> bool:
    """Whether ``--rows`` selects the entry. ``ROW@CONNECTOR`` narrows a pattern to the entries of
    matching connectors (``--rows 'ROI crop*@D'``: the budget's ROI rows on D alone), because a
    budget row runs on several connectors and one of them may be all a question needs."""
    if (names := _row_names(role)) is None:
        return True
    for pattern in patterns:
        row, _, connector = pattern.partition("@")
        if connector and not fnmatch(str(role.get("connector", role.get("row", ""))), connector):
            continue
        if any(fnmatch(name, row) for name in names):
            return True
    return False


def realism_rows() -> list[tuple[str, str]]:
    """(label, profile spec) of the realism study: ideal, hardware, hardware without each factor
    alone, and ideal with each factor alone."""
    from connector_bc.sim.realism import FACTORS

    rows = [("ideal", "ideal"), ("hardware", "hardware")]
    rows += [(f"hardware - {f}", f"hardware:{f}=off") for f in FACTORS]
    rows += [(f"ideal + {f}", f"ideal:{f}=on") for f in FACTORS]
    return rows


def _realism(scale: Scale, state: Mapping[str, Any]) -> list[Entry]:
    """k = 1 and k = 10 (h = 1, 108 car-door demos) under each profile of :func:`realism_rows`:
    which factor makes history matter, and which costs the most success. The ideal row shares its
    cells with the history-horizon study."""
    entries = []
    for label, spec in realism_rows():
        data = car_door_108(dataclasses.replace(scale, realism=spec))
        entries += [Entry(bc_cell(scale, data, seed, history=k, horizon=1), {"row": label, "realism": spec, "x": k})
                    for k in (1, 10) for seed in scale.seeds]
    return entries


def _calibration(scale: Scale, state: Mapping[str, Any]) -> list[Entry]:
    """The cheap proxy of Fig. 3 and Fig. 4 that the realism calibration matches (issue 14), under
    the scale's profile: k = 1 and k = 10 at h = 1, and m = 10 and m = 50 demos (k = h = 10, subsets
    of the 108-demo set), car door."""
    data = car_door_108(scale)
    entries = [Entry(bc_cell(scale, data, seed, history=k, horizon=1), {"curve": "history", "x": k})
               for k in (1, 10) for seed in scale.seeds]
    entries += [Entry(bc_cell(scale, data, seed, history=10, horizon=10, max_demos=m), {"curve": "demos", "x": m})
                for m in (10, 50) for seed in scale.seeds]
    return entries


POLICY_ROWS: tuple[tuple[str, str, str], ...] = (
    ("paper FF/FF (first)", "bc", "first"),
    ("paper FF/FF (ensemble)", "bc", "ensemble"),
    ("ACT (ensemble)", "act", "ensemble"),
    ("Diffusion (n:8)", "diffusion", "n:8"),
)
"""(row, policy kind, --execute) of the policies study (issue 18)."""
POLICY_DEMOS: tuple[int, ...] = (10, 25, 50, 108)
POLICIES_REALISM = "hardware"
"""The profile of the policies study while the scale's is the default ideal (issue 18)."""


def policies_scale(scale: Scale) -> Scale:
    """The scale under ``hardware`` unless another profile than ideal was asked for (--realism)."""
    if scale.realism != "ideal":
        return scale
    from connector_bc.sim.realism import resolve_realism

    return dataclasses.replace(scale, realism=resolve_realism(POLICIES_REALISM).spec)


def policy_cell(scale: Scale, data: DatasetSpec, seed: int, kind: str, execute: str,
                max_demos: int | None = None) -> BCCell:
    """A cell of policy ``kind`` executed with ``execute``, k = 10 and the kind's h (bc: 10; act,
    diffusion: their preset's); n:N is capped at h."""
    from connector_bc.policy.execution import ExecutionConfig
    from connector_bc.policy.presets import get_preset

    horizon = 10 if kind == "bc" else get_preset(scale.preset, kind=kind).horizon
    execution = ExecutionConfig.parse(execute)
    if execution.mode == "chunk":
        execution = dataclasses.replace(execution, steps=min(execution.steps, horizon))
    cell = bc_cell(scale, data, seed, history=10, horizon=horizon, max_demos=max_demos)
    return dataclasses.replace(cell, policy=kind, execution=execution.label(),
                               head=cell.head if kind == "bc" else None)


def policy_datasets(scale: Scale) -> list[tuple[str, DatasetSpec]]:
    """(label, 108-demo set) of the car door and connector D (positioning), where BC has the most
    headroom."""
    return [(scale.car_door, car_door_108(scale)),
            ("D", dataset(scale, "D", POSITIONING_SETUP, scale.grid_108, scale.val_108))]


def _policies(scale: Scale, state: Mapping[str, Any]) -> list[Entry]:
    """Stage 1 of the policies study: every row of :data:`POLICY_ROWS` at 108 demos on the car door
    and on D, under the ``hardware`` profile (:func:`policies_scale`)."""
    scale = policies_scale(scale)
    state["derived"]["realism"] = scale.realism
    entries = []
    for connector, data in policy_datasets(scale):
        n = grid_size(data.grid)
        for row, kind, execute in POLICY_ROWS:
            entries += [Entry(policy_cell(scale, data, seed, kind, execute),
                              {"row": row, "connector": connector, "x": n}) for seed in scale.seeds]
    return entries


def ranked_policy_rows(entries: Sequence[Entry], results: Mapping[str, Any], seeds: Sequence[int]) -> list[str] | None:
    """Every row of :data:`POLICY_ROWS`, highest mu_SR averaged over both connectors first (ties:
    table order); None until every cell of stage 1 is done."""
    groups = group_results([e.to_dict() for e in entries], results, ("row", "connector"))
    if not groups or any(len(v) < len(seeds) for v in groups.values()):
        return None
    order = [r for r, _, _ in POLICY_ROWS]
    score = {row: float(np.mean([summarize(v)["mu_sr"] for (r, _), v in groups.items() if r == row]))
             for row in order}
    return sorted(order, key=lambda r: (-score[r], order.index(r)))


def demos_curve_rows(ranked: Sequence[str]) -> list[str]:
    """The best two rows, and where both are one policy kind, the best row of another kind too.

    Two execution modes of one network share its trainings (``BCCell.run_key``), so alone they
    would draw one network's data efficiency twice, while the study asks how networks compare.
    (This third curve was added after the first run of stage 1 ranked the paper's network first
    and second; the best two are drawn as the rule first said.)"""
    kind = {r: k for r, k, _ in POLICY_ROWS}
    rows = list(ranked[:2])
    if len({kind[r] for r in rows}) == 1:
        rows += [r for r in ranked[2:] if kind[r] != kind[rows[0]]][:1]
    return rows


def _policies_demos(scale: Scale, state: Mapping[str, Any]) -> list[Entry]:
    """Stage 2: the demos curves (m = 10, 25, 50, 108, subsets of the same sets) of
    :func:`demos_curve_rows`."""
    ranked = ranked_policy_rows(state["entries"][0], state["results"], scale.seeds)
    if ranked is None:
        raise StageBlocked("stage 1 of the policies study is incomplete, so the best two rows are not known yet")
    state["derived"]["best_two"] = ranked[:2]
    state["derived"]["curve_rows"] = curve_rows = demos_curve_rows(ranked)
    scale = policies_scale(scale)
    rows = {r: (kind, execute) for r, kind, execute in POLICY_ROWS}
    entries = []
    for connector, data in policy_datasets(scale):
        n = grid_size(data.grid)
        counts = sorted({m for m in POLICY_DEMOS if m < n} | {n})
        for row in curve_rows:
            kind, execute = rows[row]
            entries += [Entry(policy_cell(scale, data, seed, kind, execute, max_demos=m),
                              {"row": row, "connector": connector, "x": m, "curve": "demos"})
                        for m in counts for seed in scale.seeds]
    return entries


EXECUTION_MODES: tuple[str, ...] = ("first", "n:2", "n:5", "ensemble")
"""The rows of issue 18's execution-mode table (evaluate --execute)."""


def _execution(scale: Scale, state: Mapping[str, Any]) -> list[Entry]:
    """Issue 18's execution-mode table: the paper's network (k = h = 10, 108 demos) on the car door
    and D under ``hardware`` (:func:`policies_scale`), each seed's model executed in every mode. The
    modes share one training per seed (``BCCell.run_key``), and the ``first`` cells are Table IV's
    under the same profile, so the study adds evaluations only."""
    scale = policies_scale(scale)
    state["derived"]["realism"] = scale.realism
    entries = []
    for connector, data in policy_datasets(scale):
        n = grid_size(data.grid)
        for execute in EXECUTION_MODES:
            entries += [Entry(policy_cell(scale, data, seed, "bc", execute), {"row": execute, "connector": connector, "x": n})
                        for seed in scale.seeds]
    return entries


def budget_trials(scale: Scale) -> int:
    """Fresh poses per seed of the budget's rows: 100 (the issue's), or the tiny scale's J."""
    from connector_bc.experiments.budget import BUDGET_TRIALS

    return scale.trials if scale.name == "tiny" else BUDGET_TRIALS


def _budget(scale: Scale, state: Mapping[str, Any]) -> list[Entry]:
    """Issue 36's error budget (experiments/budget.py): every row on the car door and D under
    ``hardware`` (:func:`policies_scale`), the candidate defaults also on A-C, on fresh poses per
    seed, each beside its demonstrator's own run on the same poses."""
    from connector_bc.experiments.budget import BUDGET_ROWS, CANDIDATE_CONNECTORS, row_realism, runs_teacher
    from connector_bc.experiments.cells import DemonstratorCell

    scale = policies_scale(scale)
    state["derived"]["realism"] = scale.realism
    trials = budget_trials(scale)
    datasets = dict(policy_datasets(scale))
    datasets.update({c: dataset(scale, c, POSITIONING_SETUP, scale.grid_108, scale.val_108)
                     for c in scale.connectors if c in CANDIDATE_CONNECTORS and c not in datasets})  # A-C as D
    entries, teachers = [], {}
    for connector, data in datasets.items():
        for row in BUDGET_ROWS:
            if not runs_teacher(row, connector):
                continue
            taught = dataclasses.replace(data, demonstrator=row.demonstrator, realism=row_realism(data.realism, row))
            for seed in scale.seeds:
                teacher = DemonstratorCell(taught, trials, seed)
                served = [r.label for r in BUDGET_ROWS if r.demonstrator == row.demonstrator and r.realism == row.realism]
                role = {"teacher": row.demonstrator, "connector": connector, "rows": served}
                if row.realism:  # its own teacher run: the same operator in the row's twin
                    role["realism"] = row.realism
                teachers.setdefault(teacher.key, Entry(teacher, role))
                if connector not in row.connectors:
                    continue
                demos = taught if row.demos == 108 else dataclasses.replace(taught, grid=scale.grid_300, val=scale.val_300)
                base = (bc_cell(scale, demos, seed, history=row.history, horizon=10) if row.policy == "bc" else
                        policy_cell(scale, demos, seed, row.policy, row.execute))
                cell = dataclasses.replace(base, trials=trials, inputs=row.inputs, oracle_noise=row.oracle_noise,
                                           pose_head=row.pose_head, pose_rollouts=row.pose_rollouts,
                                           pose_recovery=row.pose_recovery, pose_rollout_train=row.pose_rollout_train,
                                           select_by=row.select_by, eval_poses="fresh")
                entries.append(Entry(cell, {"row": row.label, "axis": row.axis, "connector": connector}))
    return entries + list(teachers.values())


def _pretrained(scale: Scale, state: Mapping[str, Any]) -> list[Entry]:
    """Issue 38's comparison (experiments/pretrained.py): each row on the car door and D under
    ``hardware``, on the budget's fresh poses per seed; fine-tuned Lite0 rows at the paper scale only.
    The tiny scale keeps its own image size (a smoke test)."""
    from connector_bc.experiments.pretrained import PRETRAINED_ROWS

    scale = policies_scale(scale)
    state["derived"]["realism"] = scale.realism
    trials = budget_trials(scale)
    entries = []
    for connector, data in policy_datasets(scale):
        for row in PRETRAINED_ROWS:
            if row.gpu_only and scale.name != "paper":
                continue
            size = row.image_size if row.image_size is not None and scale.name != "tiny" else data.image_size
            spec = dataclasses.replace(data, image_size=size)
            for seed in scale.seeds:
                cell = bc_cell(scale, spec, seed, vision=row.vision, history=10, horizon=10)
                if row.vision != "small_cnn":
                    cell = dataclasses.replace(cell, readout=None, pretrained=row.pretrained, frozen=row.frozen,
                                               stem_init=row.stem_init)
                cell = dataclasses.replace(cell, trials=trials, eval_poses="fresh", pose_head=row.pose_head)
                entries.append(Entry(cell, {"row": row.label, "connector": connector}))
    return entries


class StageBlocked(Exception):
    """A stage needs results of an earlier stage that are not all there (a cell failed)."""


STUDIES: dict[str, Study] = {
    "backbones": Study("backbones", "Vision backbones (k = 5, h = 1, 108 demos)", "table_1", (_backbones,)),
    "history-horizon": Study("history-horizon", "History length k and prediction horizon h", "figure_3",
                             (_history_sweep, _horizon_sweep)),
    "sensor": Study("sensor", "Sensor backbones (k = h = 10)", "table_2", (_sensor,)),
    "heads": Study("heads", "Action heads (k = h = 10)", "table_3", (_heads,)),
    "demos": Study("demos", "Number of demonstrations (subsets of one 300-demo set)", "figure_4", (_demos,)),
    "connectors": Study("connectors", "Connector geometries A-D (positioning setup) and the car door", "table_4",
                        (_connectors,)),
    "mse-vs-success": Study("mse-vs-success", "Validation MSE vs success over every cell", "claims", ()),
    "realism": Study("realism", "Realism factors: k = 1 and k = 10 under each profile (car door, 108 demos)",
                     "realism", (_realism,)),
    "calibration": Study("calibration", "Calibration proxy of Fig. 3 (k = 1, 10) and Fig. 4 (m = 10, 50)",
                         "calibration", (_calibration,)),
    "policies": Study("policies", "The paper's network against ACT and Diffusion Policy (car door and D, hardware "
                      "profile)", "policies", (_policies, _policies_demos)),
    "execution": Study("execution", "Chunk execution modes of the paper's network (car door and D, hardware "
                       "profile)", "execution", (_execution,)),
    "budget": Study("budget", "Error budget: what BC sees, what it imitates, and label noise (car door and D; "
                    "the candidate defaults also on A-C; fresh poses)", "budget", (_budget,)),
    "pretrained": Study("pretrained", "The ImageNet EfficientNet-Lite0 against random init and the cpu preset "
                        "(car door and D, hardware profile, fresh poses)", "pretrained", (_pretrained,)),
}
PAPER_ORDER: tuple[str, ...] = ("backbones", "history-horizon", "sensor", "heads", "demos", "connectors",
                                "mse-vs-success")
STUDY_NAMES: tuple[str, ...] = (*PAPER_ORDER, "realism", "calibration", "policies", "execution", "budget",
                                "pretrained", "paper")


def resolve_studies(name: str) -> list[Study]:
    """``paper``, one study name, or several joined by commas (run together, round by round)."""
    out: list[Study] = []
    for part in (p.strip() for p in name.split(",") if p.strip()):
        if part == "paper":
            found = [STUDIES[n] for n in PAPER_ORDER]
        elif part in STUDIES:
            found = [STUDIES[part]]
        else:
            raise ValueError(f"unknown study {part!r}; known: {', '.join(STUDY_NAMES)}")
        out += [s for s in found if s not in out]
    if not out:
        raise ValueError(f"no study named; known: {', '.join(STUDY_NAMES)}")
    return out


# --- the runner ------------------------------------------------------------------------------------


def estimated_cost(cell: Cell) -> float:
    """A relative cost, for ordering a round only: training samples (demos x epochs) times the k
    stacked image channels' share of a step (k = 1 cells ran ~0.6x as long as k = 10 on the cpu
    scale). Baselines train nothing and count as free."""
    if not isinstance(cell, BCCell):
        return 0.0
    return _training_cost(cell.max_demos or grid_size(cell.data.grid), cell.epochs, cell.history)


def _training_cost(demos: int, epochs: int, history: int) -> float:
    return demos * epochs * (1.0 + history / 10)


def _recorded_cost(result: Mapping[str, Any]) -> float | None:
    """:func:`estimated_cost` of a finished cell, from the config its result records (None: a
    baseline, which trains nothing)."""
    config = result.get("config", {})
    if config.get("kind") == "baseline":
        return None
    return _training_cost(config.get("max_demos") or grid_size(config["data"]["grid"]), config["epochs"],
                          config["history"])


def _model_family(policy: str, vision: str, image_size: int, frozen: bool = False) -> str:
    """What sets a cell's cost per training sample beyond :func:`estimated_cost`: the network, the
    image size (a resnet18 step at 64 px costs ~8x a small_cnn step at 96 px here) and whether its
    backbone is frozen on cached features (a frozen Lite0 trains at ~1/600 of a fine-tuned one)."""
    return f"{policy} {vision}{' frozen' if frozen else ''} {image_size}px"


def _cell_family(cell: BCCell) -> str:
    return _model_family(cell.policy, cell.vision, cell.data.image_size, cell.frozen)


@dataclass(frozen=True)
class TimedCell:
    """A finished cell's :func:`estimated_cost` (None: a baseline), wall seconds, model family, the
    trained run it used (``BCCell.run_key``) and whether another cell trained that run (an
    execution mode: its seconds are an evaluation, not a training, so the fit leaves it out)."""

    cost: float | None
    seconds: float
    family: str | None
    key: str = ""
    shares_training: bool = False


def _timed_cells(paths: Paths) -> list[TimedCell]:
    """Every finished cell under ``paths.cells``, whatever study ran it."""
    timed = []
    for path in sorted(paths.cells.glob("*.json")) if paths.cells.is_dir() else []:
        result = json.loads(path.read_text())
        config = result.get("config", {})
        try:
            cost = _recorded_cost(result)
            family = None if cost is None else _model_family(
                config.get("policy", "bc"), config["vision"], int(config["data"]["image_size"]),
                bool(config.get("frozen")))
            run = _run_key(result, path.stem)
            # an execution mode evaluates a run that its first-mode cell trained (fresh or stored
            # poses alike train their own: the run key leaves the test poses out)
            shares = config.get("execution", "first") != "first"
            timed.append(TimedCell(cost, float(result["timing"]["total_s"]), family, run, shares))
        except (KeyError, TypeError, ValueError):  # a result of an older format: no cost to learn from
            continue
    return timed


def _run_key(result: Mapping[str, Any], key: str) -> str:
    """The trained run a finished cell used (``BCCell.run_key``), or its own key when its config is
    of a format that no longer rebuilds."""
    try:
        cell = cell_from_config(dict(result["config"]))
    except (KeyError, TypeError, ValueError):
        return key
    return getattr(cell, "run_key", key)


def estimate_seconds(missing: Sequence[Cell], timed: Sequence[TimedCell]) -> tuple[float, str]:
    """Seconds the ``missing`` cells would take on one worker, from the finished cells, and how it
    was worked out.

    A trained cell costs (a + b * estimated_cost) * f. a (collection and evaluation, which do not
    grow with the demos) >= 0 and b (training) are fitted by least squares on the finished cells of
    the most common model family when they have two costs or more, else a = 0 and b is their median
    ratio. f is 1 for that family, and for another family the median ratio of its finished cells'
    seconds to the fit: one measured cell of a backbone is enough to price the others. A family
    that no finished cell has is priced as the reference family, and the text names it, so a plan
    never hides that it guessed. A cell whose training another cell shares (``BCCell.run_key``: an
    execution mode) costs a alone once that training is done or priced. A baseline costs the median
    baseline. Cells of a kind that no finished cell has are left out, and the text says so."""
    trained = [t for t in timed if t.cost is not None and not t.shares_training]
    baselines = [t.seconds for t in timed if t.cost is None]
    need_trained = [c for c in missing if isinstance(c, BCCell)]
    need_baselines = sum(not isinstance(c, BCCell) for c in missing)
    parts, seconds = [], 0.0
    if need_trained and trained:
        families = Counter(t.family for t in trained)
        reference = families.most_common(1)[0][0]
        fit = [t for t in trained if t.family == reference]
        x, y = np.array([t.cost for t in fit]), np.array([t.seconds for t in fit])
        if len(set(x.tolist())) >= 2:
            b, a = (float(v) for v in np.polyfit(x, y, 1))
            if a < 0:  # no fixed cost: the least-squares line through the origin
                a, b = 0.0, float(x @ y / (x @ x))
        else:
            a, b = 0.0, float(np.median(y / x))
        factor = {f: float(np.median([t.seconds / (a + b * t.cost) for t in trained if t.family == f]))
                  for f in families if f != reference}
        factor[reference] = 1.0
        guessed = Counter(_cell_family(c) for c in need_trained if _cell_family(c) not in factor)
        trained_runs = {t.key for t in timed if t.cost is not None}
        for c in need_trained:
            f = factor.get(_cell_family(c), 1.0)
            seconds += a * f if c.run_key in trained_runs else (a + b * estimated_cost(c)) * f
            trained_runs.add(c.run_key)
        parts.append(f"{len(fit)} trained cells of {reference}: {a:.0f} s + {b:.3f} s per cost unit")
        scaled = sorted(f for f in factor if f != reference and any(_cell_family(c) == f for c in need_trained))
        if scaled:
            parts.append("measured per family: " + ", ".join(f"{f} {factor[f]:.2f}x" for f in scaled))
        if guessed:
            parts.append("priced as " + reference + ", since none has finished (measure one first): "
                         + ", ".join(f"{f} ({n} cells)" for f, n in sorted(guessed.items())))
    elif need_trained:
        parts.append(f"{len(need_trained)} trained cells left out: none has finished")
    if need_baselines and baselines:
        seconds += need_baselines * float(np.median(baselines))
        parts.append(f"{len(baselines)} baselines: {np.median(baselines):.0f} s each")
    elif need_baselines:
        parts.append(f"{need_baselines} baselines left out: none has finished")
    return seconds, "; ".join(parts)


@dataclass
class StudyState:
    study: Study
    entries: list[list[Entry]] = dataclasses.field(default_factory=list)
    derived: dict[str, Any] = dataclasses.field(default_factory=dict)
    blocked: str | None = None

    def view(self, results: Mapping[str, Any]) -> dict[str, Any]:
        return {"entries": self.entries, "results": results, "derived": self.derived}


def _log(message: str) -> None:
    print(f"[study {time.strftime('%H:%M:%S')}] {message}", file=sys.stderr, flush=True)


def plan_round(states: Sequence[StudyState], scale: Scale, results: Mapping[str, Any], round_: int) -> list[Entry]:
    """The entries of stage ``round_`` of every study that has one (and is not blocked)."""
    out: list[Entry] = []
    for state in states:
        if round_ >= len(state.study.stages) or state.blocked:
            continue
        try:
            entries = state.study.stages[round_](scale, state.view(results))
        except StageBlocked as exc:
            state.blocked = str(exc)
            continue
        state.entries.append(entries)
        out += entries
    return out


def write_manifest(paths: Paths, state: StudyState, scale: Scale, command: str, results: Mapping[str, Any],
                   backend: str = "") -> Path:
    entries = [e for stage in state.entries for e in stage]
    done = sum(e.key in results for e in entries)
    trials = {getattr(e.cell, "trials", None) for e in entries}
    # a study that sets its own J (the budget's 100 fresh poses) says so, not the scale's 30
    header = scale.header(trials.pop() if len(trials) == 1 and None not in trials else None)
    manifest = {
        "study": state.study.name, "title": state.study.title, "source": state.study.source,
        "scale": dataclasses.asdict(scale), "header": header, "command": command, "backend": backend,
        "derived": state.derived, "blocked": state.blocked,
        "cells_total": len(entries), "cells_done": done,
        "complete": state.blocked is None and done == len(entries) and len(state.entries) == len(state.study.stages),
        "entries": [{**e.to_dict(), "stage": i} for i, stage in enumerate(state.entries) for e in stage],
        "updated": time.strftime("%Y-%m-%dT%H:%M:%S%z"),
    }  # fmt: skip
    path = Path(paths.out) / "studies" / f"{state.study.name}.json"
    write_json_atomic(path, manifest)
    return path


def run_studies(names: Sequence[str] | str, scale: Scale, paths: Paths, backend: Any, *, command: str = "",
                device: str = "auto", dry_run: bool = False,
                after_cell: Callable[[], None] | None = None, rows: Sequence[str] | None = None) -> dict[str, Any]:
    """Run the studies' missing cells round by round and write their manifests.

    ``after_cell`` is called after each finished cell, once the manifests are updated (the command
    re-renders the report there, so results can be committed as they complete).
    Returns ``{"studies": {name: manifest path}, "ran": n, "skipped": n, "failed": {key: error}}``.
    A failed cell is logged and left missing (a re-run retries it); a stage that needs it is
    blocked and reported. ``rows`` (shell-style patterns, e.g. ``"hardware - *"``) runs only the
    entries whose row matches one (entries without a row always run); the manifests still list every
    entry, so the report shows the rest as missing.
    """
    studies = resolve_studies(names if isinstance(names, str) else ",".join(names))
    states = [StudyState(s) for s in studies]
    results: dict[str, Any] = {}
    failed: dict[str, str] = {}
    ran = skipped = 0
    ctx = CellContext(paths=paths, threads=getattr(backend, "threads", 1), device=device)
    round_ = 0
    while any(round_ < len(s.study.stages) for s in states):
        entries = plan_round(states, scale, results, round_)
        cells = {e.cell.key: e.cell for e in entries}
        # A later round re-plans cells an earlier one had (the h sweep's h = 1 cells are the k
        # sweep's): those are in `results` already, so each cell is read and counted once.
        for key in cells.keys() - results.keys():
            if (r := load_result(paths, key)) is not None:
                results[key] = r
                skipped += 1
        # Longest first: a pool that ends a round on a long cell leaves its other workers idle
        # (the demos study's m = 300 cells are ~30x its m = 10 cells). The sort is stable.
        missing = sorted((c for k, c in cells.items() if k not in results), key=estimated_cost, reverse=True)
        skipped_rows = 0
        if rows is not None:  # the other rows' cells stay planned (and counted), but are not run
            wanted = {e.cell.key for e in entries if _wanted(e.role, rows)}
            skipped_rows = sum(c.key not in wanted for c in missing)
            missing = [c for c in missing if c.key in wanted]
        _log(f"round {round_ + 1}: {len(cells)} cells, {len(cells) - len(missing) - skipped_rows} done, "
             f"{len(missing)} to run" + (f", {skipped_rows} outside --rows" if skipped_rows else "")
             + (f" on {backend.describe()}" if missing and not dry_run else ""))
        if dry_run:
            for cell in missing:
                _log(f"  would run {cell.key}: {cell.label()}")
            if missing:
                seconds, how = estimate_seconds(missing, _timed_cells(paths))
                _log(f"  estimate: about {seconds / 3600:.1f} h on one worker, at the rate this folder's "
                     f"finished cells ran ({how})")
        elif missing:
            finished = 0
            for state in states:  # a report can be drawn from the start, with the cells reused so far
                write_manifest(paths, state, scale, command, results, backend.describe())

            def on_done(cell: Cell, result: dict[str, Any] | None, error: BaseException | None) -> None:
                nonlocal ran, finished
                finished += 1
                if error is not None:
                    failed[cell.key] = f"{type(error).__name__}: {error}"
                    _log(f"FAILED {cell.key} {cell.label()}: {failed[cell.key]}")
                    return
                if not paths.result(cell.key).is_file():  # a remote worker without the shared file system
                    write_json_atomic(paths.result(cell.key), result)
                results[cell.key] = result
                ran += 1
                sr = result["eval"]["success_rate"]
                _log(f"done {cell.key} {cell.label()} ({finished}/{len(missing)} this round): SR {100 * sr:.1f} %, "
                     f"{result['timing']['total_s']:.0f} s")
                for state in states:  # manifests stay current, so a report can be drawn mid-study
                    write_manifest(paths, state, scale, command, results, backend.describe())
                if after_cell is not None:
                    after_cell()

            backend.run(missing, ctx, on_done)
        round_ += 1
    manifests = {} if dry_run else {s.study.name: write_manifest(paths, s, scale, command, results,
                                                                 backend.describe()) for s in states}
    for state in states:
        if state.blocked:
            _log(f"{state.study.name}: blocked: {state.blocked}")
    return {"studies": manifests, "ran": ran, "skipped": skipped, "failed": failed}


__all__ = ["PAPER_ORDER", "STUDIES", "STUDY_NAMES", "Entry", "Study", "bc_cell", "best_history", "dataset",
           "estimated_cost", "group_results", "resolve_studies", "run_studies", "summarize"]
