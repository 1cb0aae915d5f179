"""The error budget's report page (issue 36, ``connector-bc study budget``): one row per
(connector, budget row) with the teacher's own success beside BC's, every rate with its 95 %
Wilson interval, each row against the reference and against the spiral by McNemar's exact test on
the same fresh poses, the perception curve, and the points each axis moves.

Rows pair pose by pose: every BC row and every teacher of one seed ran on the same fresh poses
(seed 1000 + s), checked here before a paired test is made.
"""

from __future__ import annotations

import json
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

from connector_bc.experiments.budget import (BUDGET_ROWS, CAR_DOOR_SPIRAL, D_COARSE, ORACLE_SIGMAS, ROI_NOTE, SPIRAL,
                                             VERDICT_ROWS)
from connector_bc.experiments.report_tables import (BLUE, GREEN, Column, StudyReport, Table, _expected_seeds, _figure,
                                                    _num, _realism_note, failure_counts, fmt_rate, fmt_test,
                                                    paired_test, pooled_rate)

PROBES_FILE = "probes/budget.json"
"""Under the study folder: the webcam's precision from the feature probe of the reference runs
(scripts/budget_probe.py), drawn beside the perception curve."""


def _collect(manifest: Mapping[str, Any], results: Mapping[str, Any]):
    """(connector, row label) -> BC results, and (connector, demonstrator) -> teacher results."""
    bc: dict[tuple[str, str], list] = {}
    teachers: dict[tuple[str, str], list] = {}
    for entry in manifest["entries"]:
        role, r = entry["role"], results.get(entry["key"])
        if r is None:
            continue
        if "teacher" in role:
            teachers.setdefault((role["connector"], role["teacher"], role.get("realism", "")), []).append(r)
        else:
            bc.setdefault((role["connector"], role["row"]), []).append(r)
    return bc, teachers


def budget_rows(manifest: Mapping[str, Any], results: Mapping[str, Any]) -> list[dict[str, Any]]:
    bc, teachers = _collect(manifest, results)
    connectors = list(dict.fromkeys(e["role"]["connector"] for e in manifest["entries"]))
    rows = []
    for connector in connectors:
        reference = bc.get((connector, "reference"), [])
        for row in BUDGET_ROWS:
            mine = bc.get((connector, row.label))
            if not mine:
                continue
            seeds = {r["seed"] for r in mine}
            teacher = [r for r in teachers.get((connector, row.demonstrator, row.realism), []) if r["seed"] in seeds]
            spiral = [r for r in teachers.get((connector, SPIRAL, ""), []) if r["seed"] in seeds]
            short = [r for r in bc.get((connector, f"{row.label} k=1"), []) if r["seed"] in seeds]
            steps = [e["steps"] for r in mine for e in r["eval"]["episodes"] if e["success"]]
            demo = [r["eval"]["mean_steps_demonstrations"] for r in mine if r["eval"].get("mean_steps_demonstrations")]
            rates = [100.0 * r["eval"]["success_rate"] for r in mine]
            rows.append({
                "connector": connector, "row": row.label, "axis": row.axis, "teacher_name": row.demonstrator,
                "teacher": pooled_rate(teacher) if teacher else None, "bc": pooled_rate(mine),
                "seed_rates": ", ".join(f"{v:.0f}" for v in rates),
                "gap": paired_test(mine, teacher) if teacher else None,
                "vs_spiral": paired_test(mine, spiral) if spiral and row.demonstrator != SPIRAL else None,
                "vs_reference": paired_test(mine, reference) if row.label != "reference" and reference else None,
                "history_gain": paired_test(mine, short) if short else None,
                "t_ratio": (sum(steps) / len(steps)) / (sum(demo) / len(demo)) if steps and demo else None,
                "failures": failure_counts(mine), "seeds": f"{len(mine)}/{_expected_seeds(manifest)}",
            })
    return rows


def _table(rows: list[dict[str, Any]]) -> Table:
    return Table([
        Column("connector", "Connector"), Column("row", "Row"), Column("axis", "Axis"),
        Column("teacher_name", "Teacher"), Column("teacher", "Teacher's own SR % [95 % CI]", fmt_rate),
        Column("bc", "BC SR % [95 % CI]", fmt_rate), Column("seed_rates", "BC per seed %"),
        Column("gap", "BC - teacher (p)", fmt_test), Column("vs_reference", "vs reference (p)", fmt_test),
        Column("vs_spiral", "BC - spiral (p)", fmt_test),
        Column("history_gain", "k = 10 - k = 1 (p)", fmt_test), Column("t_ratio", "t_bc / t_demo", _num(2)),
        Column("failures", "BC failures"), Column("seeds", "seeds"),
    ], rows)  # fmt: skip


def _probes(study_dir: Path) -> dict[str, Any]:
    path = study_dir / PROBES_FILE
    return json.loads(path.read_text()) if path.is_file() else {}


def _perception_figure(rows: list[dict[str, Any]], probes: Mapping[str, Any], out: Path) -> Path | None:
    """SR against the oracle's lateral σ (its yaw σ is twice it in degrees), one panel per
    connector: the reference (camera only) as a dashed line, the webcam's probe RMSE as a dotted one."""
    connectors = [c for c in dict.fromkeys(r["connector"] for r in rows)
                  if any(r["connector"] == c and r["row"] in ORACLE_SIGMAS for r in rows)]
    if not connectors:
        return None

    def draw(axes) -> None:
        for ax, connector in zip(axes, connectors):
            points = sorted((ORACLE_SIGMAS[r["row"]][0], r["bc"]) for r in rows
                            if r["connector"] == connector and r["row"] in ORACLE_SIGMAS)
            xs = [x for x, _ in points]
            ax.errorbar(xs, [p["sr"] for _, p in points], yerr=[[p["sr"] - p["lo"] for _, p in points],
                                                                [p["hi"] - p["sr"] for _, p in points]],
                        color=BLUE, marker="o", capsize=3, label="BC + oracle pose (95 % CI)")
            reference = next((r["bc"] for r in rows if r["connector"] == connector and r["row"] == "reference"), None)
            if reference:
                ax.axhline(reference["sr"], color=GREEN, linestyle="--", label=f"BC, camera only ({reference['sr']:.0f} %)")
            probe = probes.get(connector)
            if probe:
                ax.axvline(probe["lateral_rmse_mm"], color="gray", linestyle=":",
                           label=f"webcam probe RMSE ({probe['lateral_rmse_mm']:.2f} mm)")
            ax.set_title(connector, fontsize=9)
            ax.set_xlabel("oracle σ lateral (mm); yaw σ = 2 × it (deg)")
            ax.set_ylim(0, 105)
            ax.legend(fontsize=7, loc="lower left")
        axes[0].set_ylabel("success rate (%)")

    return _figure(out / "budget_perception", draw, (4.2 * len(connectors), 3.6), panels=len(connectors))


def _axis_notes(rows: list[dict[str, Any]]) -> list[str]:
    """How many points each axis moves BC against the reference, paired, per connector."""
    notes = []
    for connector in dict.fromkeys(r["connector"] for r in rows):
        by_row = {r["row"]: r for r in rows if r["connector"] == connector}
        parts = []
        for axis, labels in VERDICT_ROWS.items():
            found = [by_row[label] for label in labels if label in by_row and by_row[label]["vs_reference"]]
            for row in found:
                test = row["vs_reference"]
                parts.append(f"{axis} ({row['row']}): {test.delta_points:+.1f} points, p {test.p_value:.2g}"
                             + ("" if test.holds() else ", within noise"))
        if parts:
            notes.append(f"{connector}, each row against the reference on the same poses: " + "; ".join(parts) + ".")
    return notes


def selected_pose_rmse(result: Mapping[str, Any]) -> dict[str, float] | None:
    """A pose-head cell's validation RMSE (mm, mm, deg) at its selected epoch, or None."""
    train = result.get("train") or {}
    epochs, best = train.get("epochs") or [], train.get("best_epoch")
    return epochs[best - 1].get("val_pose_rmse") if best and len(epochs) >= best else None


def _pose_head_notes(manifest: Mapping[str, Any], results: Mapping[str, Any]) -> list[str]:
    """How precisely each learned-sight row's head sees on the validation demos, beside the oracle rows."""
    bc, _ = _collect(manifest, results)
    notes = []
    for (connector, label), cells in bc.items():
        seen = [(r["seed"], v) for r in cells if (v := selected_pose_rmse(r))]
        if not seen:
            continue
        parts = ", ".join(f"seed {seed}: dx {v['dx_mm']:.2f} mm, dy {v['dy_mm']:.2f} mm, yaw {v['dyaw_deg']:.2f}°"
                          for seed, v in sorted(seen))
        notes.append(f"Pose head of '{label}', {connector}: its RMSE on the validation demos at the selected epoch "
                     f"({parts}); the oracle rows' σ is per step, this is the estimate's error.")
    return notes


def report_budget(manifest, results, paper, out: Path) -> StudyReport:
    rows = budget_rows(manifest, results)
    probes = _probes(Path(out).parent)
    figure = _perception_figure(rows, probes, Path(out))
    notes = [_realism_note(manifest),
             "Every row on fresh poses per seed (seed 1000 + s), its teacher on the same poses; SR pooled over "
             "seeds with its 95 % Wilson interval. Differences are paired pose by pose (McNemar's exact test, p "
             "two-sided); '—' where a pair did not run.",
             "t_bc / t_demo: mean steps of BC's successful trials over the mean steps of its training demos.",
             *_axis_notes(rows), CAR_DOOR_SPIRAL + ".", D_COARSE + ".", ROI_NOTE]
    notes += _pose_head_notes(manifest, results)
    for connector, probe in probes.items():
        notes.append(f"Webcam precision, {connector}: a ridge probe of the reference policy's vision features "
                     f"reads dx {probe['dx_rmse_mm']:.2f} mm, dy {probe['dy_rmse_mm']:.2f} mm and yaw "
                     f"{probe['dyaw_rmse_deg']:.2f}° RMSE (R² yaw {probe['dyaw_r2']:.2f}) on the validation demos "
                     f"({probe['run']}).")
    return StudyReport("budget", manifest["title"], dict(manifest), _table(rows), figure, notes, [])
