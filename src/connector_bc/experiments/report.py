"""The study report of one folder: per study a markdown page in the paper's layout with the paper's
numbers in side columns, a CSV, and the figure (PNG + PDF) drawn like the paper's; one HTML page
with all of them and a "does the finding hold in the twin?" line per paper claim, computed from
the cells.

Everything is rendered from ``OUT/studies/<name>.json`` (the manifests) and ``OUT/cells/*.json``,
so a report can be drawn at any time, also from a study that is still running (missing cells
show as their count, e.g. ``2/3 seeds``).

This module is the registry and the writer; each kind of page renders in its own module
(:data:`RENDERERS` says which), their shared pieces are in ``report_tables.py``, the HTML index in
``report_index.py`` and the provenance notes in ``report_notes.py``.
"""

from __future__ import annotations

import json
from collections.abc import Callable, Mapping, Sequence
from pathlib import Path
from typing import Any

from connector_bc.experiments.budget_report import report_budget
from connector_bc.experiments.calibration_report import report_calibration
from connector_bc.experiments.cells import load_results
from connector_bc.experiments.components_report import report_backbones, report_heads, report_sensor
from connector_bc.experiments.connectors_report import report_connectors
from connector_bc.experiments.demos_report import report_demos
from connector_bc.experiments.history_report import report_history_horizon
from connector_bc.experiments.mse_report import report_mse_vs_success
from connector_bc.experiments.policies_report import report_execution, report_policies
from connector_bc.experiments.pretrained_report import report_pretrained
from connector_bc.experiments.realism_report import report_realism
from connector_bc.experiments.report_index import index_html
from connector_bc.experiments.report_notes import demonstrator_note, images_note, numerics_note
from connector_bc.experiments.report_tables import StudyReport, paper_values
from connector_bc.experiments.studies import PAPER_ORDER


RENDERERS: dict[str, Callable[..., StudyReport]] = {
    "realism": report_realism,
    "calibration": report_calibration,
    "backbones": report_backbones,
    "history-horizon": report_history_horizon,
    "sensor": report_sensor,
    "heads": report_heads,
    "demos": report_demos,
    "connectors": report_connectors,
    "mse-vs-success": report_mse_vs_success,
    "policies": report_policies,
    "execution": report_execution,
    "budget": report_budget,
    "pretrained": report_pretrained,
}


# --- writing ----------------------------------------------------------------------------------------


def load_manifests(out: Path) -> dict[str, dict[str, Any]]:
    found = {p.stem: json.loads(p.read_text()) for p in (Path(out) / "studies").glob("*.json")}
    order = [*PAPER_ORDER, *(n for n in RENDERERS if n not in PAPER_ORDER)]  # the paper's, then the rest
    return {n: found[n] for n in order if n in found}


def _markdown(rep: StudyReport, paper: Mapping[str, Any]) -> str:
    m = rep.manifest
    source = paper.get(m["source"], {}) if m["source"] != "claims" else {}
    lines = [f"# {rep.title}" + (f" ({source.get('name')})" if source else ""), ""]
    lines += [f"> {line}" if not line.startswith("-") else f"> {line}" for line in m["header"]]
    lines += [f"> **Data:** {rep.demonstrator_note}" for _ in [0] if rep.demonstrator_note]
    lines += ["", f"Command: `{m['command']}`" if m.get("command") else "",
              f"Cells: {m['cells_done']}/{m['cells_total']} done" + ("" if m.get("complete") else " (incomplete)")
              + (f"; blocked: {m['blocked']}" if m.get("blocked") else "") + f"; updated {m['updated']}.", ""]
    if source:
        lines += [f"Paper setting: {source.get('setting', '')}.", ""]
    lines += [rep.table.markdown(), ""]
    if rep.figure is not None:
        lines += [f"![{rep.name}]({rep.figure.name}) ([PDF]({rep.figure.with_suffix('.pdf').name}))", ""]
    lines += [f"- {n}" for n in rep.notes]
    if rep.claims:
        lines += ["", "Does the finding hold in the twin?", ""] + [f"- {c.line()}" for c in rep.claims]
    return "\n".join(lines).replace("\n\n\n", "\n\n") + "\n"


def write_report(out: Path, names: Sequence[str] | None = None, report_dir: Path | None = None) -> dict[str, Any]:
    """Render the studies of ``out`` (all with a manifest, or ``names``) into ``report_dir``
    (default ``out/report``): <study>.md/.csv/[.png/.pdf] and index.html. Returns the paths."""
    out = Path(out)
    report_dir = Path(report_dir or out / "report")
    report_dir.mkdir(parents=True, exist_ok=True)
    paper = paper_values()
    results = load_results(out)
    manifests = load_manifests(out)
    if manifests and "mse-vs-success" not in manifests:  # the scatter needs no run of its own
        first = next(iter(manifests.values()))
        manifests["mse-vs-success"] = {**first, "study": "mse-vs-success", "source": "claims", "entries": [],
                                       "title": "Validation MSE vs success over every cell", "derived": {},
                                       "command": "", "cells_total": 0, "cells_done": 0, "blocked": None}
    if names is not None:
        manifests = {n: m for n, m in manifests.items() if n in names}
    reports = []
    for name, manifest in manifests.items():
        rep = RENDERERS[name](manifest, results, paper, report_dir)
        rep.demonstrator_note = " ".join(filter(None, (demonstrator_note(manifest, results),
                                                        images_note(manifest, results),
                                                        numerics_note(manifest, results))))
        (report_dir / f"{name}.md").write_text(_markdown(rep, paper))
        rep.table.write_csv(report_dir / f"{name}.csv")
        reports.append(rep)
    index = report_dir / "index.html"
    index.write_text(index_html(reports, paper))
    return {"dir": report_dir, "index": index, "studies": [r.name for r in reports],
            "claims": [c for r in reports for c in r.claims], "reports": reports}


__all__ = ["RENDERERS", "load_manifests", "write_report"]
