"""The rule-based baselines table of the one-page report (issue 15): every connector, setup and
search, one success column per realism profile, the paper's stride search beside it.

Its input is what ``python -m connector_bc.experiments.baseline_results --realism P --json
ROOT/baselines/P.json`` writes, one file per profile; the page's studies come from cells, the
baselines from these files, so the page shows both without re-running either.
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

from connector_bc.experiments.baseline_results import format_failures
from connector_bc.experiments.report_tables import Column, Table, paper_values

BASELINES_FOLDER = "baselines"


def _pct(v: Any) -> str:
    return "—" if v is None else f"{v:.1f}"


def _failures(failures: dict[str, int] | None) -> str:
    return format_failures(failures, empty="—")


def load_baselines(root: Path) -> dict[str, list[dict[str, Any]]]:
    """profile label -> its evaluations, from ROOT/baselines/*.json, ideal first."""
    folder = Path(root) / BASELINES_FOLDER
    found: dict[str, list[dict[str, Any]]] = {}
    for path in sorted(folder.glob("*.json")) if folder.is_dir() else []:
        records = json.loads(path.read_text())
        if not isinstance(records, list) or not records:
            raise ValueError(f"{path}: expected a non-empty list of baseline evaluations, got {type(records).__name__}")
        label = str(records[0].get("realism", path.stem))
        found[label] = records
    return dict(sorted(found.items(), key=lambda kv: (kv[0] != "ideal", kv[0])))


def baselines_table(runs: dict[str, list[dict[str, Any]]]) -> Table:
    """One row per (connector, setup, policy); per profile its success rate, trials and failures.
    The paper's column holds its one baseline number, the stride search on the car door."""
    paper_stride = paper_values()["figure_4"]["stride_search"]
    columns = [Column("connector", "connector"), Column("setup", "setup"), Column("policy", "policy")]
    rows: dict[tuple[str, str, str], dict[str, Any]] = {}
    for label, records in runs.items():
        columns += [Column(f"sr@{label}", f"SR % · {label}", _pct), Column(f"n@{label}", f"trials · {label}"),
                    Column(f"fail@{label}", f"failures · {label}", _failures)]
        for r in records:
            row = rows.setdefault((r["connector"], r["setup"], r["policy"]),
                                  {"connector": r["connector"], "setup": r["setup"], "policy": r["policy"]})
            row.update({f"sr@{label}": 100 * r["success_rate"], f"n@{label}": str(r["trials"]),
                        f"fail@{label}": r["failures"]})
    for (connector, setup, policy), row in rows.items():
        is_papers = connector == "car_door" and setup == "car_door" and policy.startswith("stride")
        row["paper"] = paper_stride if is_papers else None
    columns.append(Column("paper", "paper SR % (stride search, car door)", _pct))
    return Table(columns, list(rows.values()))


__all__ = ["BASELINES_FOLDER", "baselines_table", "load_baselines"]
