"""Issue 37's fidelity table: how close each profile's twin comes to the paper's numbers, in points
of success rate, on the set a profile may be calibrated on and on the set it never sees.

| set | the paper's points | the twin's value |
|---|---|---|
| calibration | Fig. 3: k = 1 and k = 10 (h = 1); Fig. 4: m = 10, 50 and 100 | μ_SR of the history sweep; the median over seeds of the demos study (the paper plots medians) |
| held-out | Table IV: A-D; Table II: the four sensor backbones; Table III: the two transformer heads; Fig. 4's stride search | μ_SR of the connectors, sensor and heads studies; the stride search on the car door, pooled over its seeds |

Table III's feedforward head is Table II's feedforward row (the same network, the same cell), so
it is counted once. The paper's Fig. 4 has no m = 108: its m = 100 point stands beside the demos
study's m = 100 subset, and the 108-demo cell is Fig. 3's k = 10. The spiral search has no number
in the paper, so it is listed without entering the error. MAE = the mean of |twin − paper| over
the points a profile ran; the issue's aim is ≤ 10 points on both sets.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Any

from connector_bc.experiments.report_tables import Column, StudyReport, Table, _num, paper_values

CALIBRATION, HELD_OUT = "calibration", "held-out"
MAE_AIM = 10.0
"""Issue 37's aim for the mean absolute error on both sets, points."""


@dataclass(frozen=True)
class PaperPoint:
    """One of the paper's numbers and where a profile's report holds the twin's: the row of study
    ``study`` whose column ``key`` reads ``value``, its column ``ours``; the paper's in ``paper``."""

    label: str
    split: str
    study: str
    key: str
    value: str
    ours: str
    paper: str


def _history(k: int) -> PaperPoint:
    return PaperPoint(f"Fig. 3, k = {k} (h = 1)", CALIBRATION, "history-horizon", "x", str(k), "mu_sr_k", "paper_mu_sr_k")


def _demos(m: int) -> PaperPoint:
    return PaperPoint(f"Fig. 4, m = {m} (median)", CALIBRATION, "demos", "m", str(m), "median_sr", "paper_median")


def _connector(c: str) -> PaperPoint:
    return PaperPoint(f"Table IV, {c}", HELD_OUT, "connectors", "metric", "μ_SR", c, f"paper_{c}")


def _component(table: str, study: str, model: str) -> PaperPoint:
    return PaperPoint(f"{table}, {model}", HELD_OUT, study, "model", model, "mu_sr", "paper_mu_sr")


POINTS: tuple[PaperPoint, ...] = (
    _history(1), _history(10), _demos(10), _demos(50), _demos(100),
    *(_connector(c) for c in "ABCD"),
    *(_component("Table II", "sensor", m) for m in ("Feedforward", "LSTM", "ROCKET", "1DCNN")),
    *(_component("Table III", "heads", m) for m in ("Transformer_Full", "Transformer_Encoder")),
)
SEARCHES = {"stride": "Fig. 4, stride search (car door)", "spiral": "spiral search (car door; not in the paper)"}


def _float(v: Any) -> float | None:
    try:
        return None if v is None else float(v)
    except ValueError:  # a formatted '—'
        return None


def _lookup(reports: Mapping[str, StudyReport], point: PaperPoint) -> tuple[float | None, float | None]:
    """(twin, paper) of the point in one profile's reports; None where it did not run."""
    rep = reports.get(point.study)
    if rep is None:
        return None, None
    for row in rep.table.rows:
        if str(row.get(point.key)) == point.value:
            return _float(row.get(point.ours)), _float(row.get(point.paper))
    return None, None


def _search_rate(records: Sequence[Mapping[str, Any]], policy: str) -> float | None:
    mine = [r for r in records if r["policy"] == policy and r["connector"] == "car_door" and r["setup"] == "car_door"]
    trials = sum(r["trials"] for r in mine)
    return 100 * sum(r["success_rate"] * r["trials"] for r in mine) / trials if trials else None


def fidelity(profiles: Mapping[str, Mapping[str, StudyReport]],
             baselines: Mapping[str, Sequence[Mapping[str, Any]]]) -> tuple[Table, Table]:
    """(the points, one row each: the paper's value and each profile's; the error, one row per set:
    each profile's MAE and how many points it ran). ``profiles``: label -> its study reports;
    ``baselines``: label -> its search evaluations (baseline_table.load_baselines)."""
    paper = paper_values()
    rows: list[dict[str, Any]] = []
    for point in POINTS:
        row: dict[str, Any] = {"point": point.label, "split": point.split, "paper": None}
        for label, reports in profiles.items():
            twin, theirs = _lookup(reports, point)
            row[label] = twin
            row["paper"] = row["paper"] if row["paper"] is not None else theirs
        rows.append(row)
    for policy, label in SEARCHES.items():
        row = {"point": label, "split": HELD_OUT if policy == "stride" else "listed",
               "paper": paper["figure_4"]["stride_search"] if policy == "stride" else None}
        row.update({p: _search_rate(baselines.get(p, ()), policy) for p in profiles})
        rows.append(row)
    errors = []
    for split in (CALIBRATION, HELD_OUT):
        error: dict[str, Any] = {"split": split}
        for label in profiles:
            gaps = [abs(r[label] - r["paper"]) for r in rows
                    if r["split"] == split and r.get(label) is not None and r["paper"] is not None]
            error[label] = sum(gaps) / len(gaps) if gaps else None
            error[f"n@{label}"] = f"{len(gaps)}/{sum(r['split'] == split for r in rows)}"
        errors.append(error)
    labels = list(profiles)
    points = Table([Column("point", "the paper's point"), Column("split", "set"), Column("paper", "paper μ_SR %", _num(1)),
                    *(Column(p, f"twin · {p}", _num(1)) for p in labels)], rows)
    mae = Table([Column("split", "set"),
                 *(c for p in labels for c in (Column(p, f"MAE · {p} (points)", _num(1)), Column(f"n@{p}", f"points · {p}")))],
                errors)
    return points, mae


def fidelity_markdown(points: Table, mae: Table) -> str:
    """The page's fidelity section as markdown (what the README and the results pages quote)."""
    return ("# Fidelity: the twin's μ_SR against the paper's, by profile\n\n"
            "Rendered by `connector-bc study report docs/results/studies` from the cells of every profile's folder "
            f"(experiments/fidelity.py says which point is which). Aim: an MAE ≤ {MAE_AIM:.0f} points on both sets "
            "(issue 37).\n\n" + mae.markdown() + "\n\n" + points.markdown() + "\n")


__all__ = ["CALIBRATION", "HELD_OUT", "MAE_AIM", "POINTS", "SEARCHES", "PaperPoint", "fidelity", "fidelity_markdown"]
