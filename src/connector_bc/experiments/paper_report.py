"""One page for the whole paper (issue 15): every study folder under a root (one ``--out`` per
realism profile, e.g. ``docs/results/studies/cpu`` and ``cpu-hardware``) side by side.

Each study gets one section whose table holds, per row of the paper's table, the headline numbers
of every profile that ran it and the paper's own columns once; the figures of every profile follow.
The page ends with the summary of every claim of the paper: its verdict under each profile. Each
folder keeps its own full report (``<folder>/report/``), which this page links, so nothing of the
per-folder detail is lost; the page only lines them up.
"""

from __future__ import annotations

import html
import os
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from connector_bc.experiments.baseline_table import BASELINES_FOLDER, baselines_table, load_baselines
from connector_bc.experiments.fidelity import MAE_AIM, fidelity, fidelity_markdown
from connector_bc.experiments.report import write_report
from connector_bc.experiments.report_index import PAGE_CSS
from connector_bc.experiments.report_tables import Claim, Column, StudyReport, Table, paper_values

HEADLINE = {"mu_sr", "sigma_sr", "seeds", "mu_sr_k", "sigma_sr_k", "seeds_k", "mu_sr_h", "sigma_sr_h", "seeds_h",
            "median_sr", "min_sr", "max_sr", "t_ratio", "seconds_per_cell"}
"""The columns a profile contributes to a merged table when its table has any of them (the rest stay
in the folder's own report); a table with none of them (Table IV's connectors, the realism and
calibration grids) contributes every column."""
ROW_KEYS: Mapping[str, tuple[str, ...]] = {"policies": ("connector", "policy", "m"), "execution": ("connector", "policy", "m")}
"""The columns that name a row, where the first column alone does not."""
UNMERGED = {"mse-vs-success"}
"""Studies whose rows are cells, not the paper's rows: shown per profile (figure and claim) only."""
SMOKE_SCALES = {"tiny"}
"""Folders at these scales are smoke tests, never results: left out unless asked for by name."""


@dataclass
class Folder:
    label: str
    """The profile as the page names it (the manifests' ``scale.realism``; the folder's name if two
    folders share a profile)."""
    path: Path
    reports: dict[str, StudyReport]


def study_folders(root: Path) -> list[Path]:
    """The study folders directly under ``root`` (a ``studies/`` folder of manifests inside), without
    smoke-test scales, ideal first."""
    import json

    found = []
    for child in sorted(p for p in Path(root).iterdir() if (p / "studies").is_dir()):
        scales = {json.loads(m.read_text())["scale"]["name"] for m in (child / "studies").glob("*.json")}
        if scales and not scales <= SMOKE_SCALES:
            found.append(child)
    return found


def _profile(reports: Mapping[str, StudyReport]) -> str:
    names = {r.manifest["scale"].get("realism", "ideal") for r in reports.values() if r.manifest.get("scale")}
    return ", ".join(sorted(names)) or "ideal"


def load_folders(root: Path) -> list[Folder]:
    """Render every folder's own report (as ``connector-bc study report FOLDER`` does) and keep its
    study reports for the page."""
    folders = []
    for path in study_folders(root):
        written = write_report(path)
        reports = {r.name: r for r in written["reports"]}
        folders.append(Folder(_profile(reports), path, reports))
    labels = [f.label for f in folders]
    for f in folders:
        if labels.count(f.label) > 1:
            f.label = f"{f.label} ({f.path.name})"
    return sorted(folders, key=lambda f: (f.label != "ideal", f.label))


def _key(rep: StudyReport, row: Mapping[str, Any]) -> tuple[str, ...]:
    names = ROW_KEYS.get(rep.name, (rep.table.columns[0].key,))
    return tuple(str(row.get(n)) for n in names)


def merged_table(name: str, folders: Sequence[Folder]) -> Table:
    """One table for study ``name``: the row names, then each profile's headline columns (headers
    suffixed by the profile), then the paper's columns, taken from the first profile that has them."""
    present = [f for f in folders if name in f.reports]
    first = present[0].reports[name]
    key_names = ROW_KEYS.get(name, (first.table.columns[0].key,))
    columns = [c for c in first.table.columns if c.key in key_names]
    paper_columns: dict[str, Column] = {}
    rows: dict[tuple[str, ...], dict[str, Any]] = {}
    for f in present:
        rep = f.reports[name]
        ours = [c for c in rep.table.columns if c.key not in key_names and not c.key.startswith("paper_")]
        if any(c.key in HEADLINE for c in ours):
            ours = [c for c in ours if c.key in HEADLINE]
        header = lambda c: f"{c.header.replace(' (twin)', '')} · {f.label}"  # noqa: E731
        columns += [Column(f"{c.key}@{f.label}", header(c), c.fmt) for c in ours]
        for c in rep.table.columns:
            if c.key.startswith("paper_"):
                paper_columns.setdefault(c.key, c)
        for row in rep.table.rows:
            merged = rows.setdefault(_key(rep, row), {k: row.get(k) for k in key_names})
            merged.update({f"{c.key}@{f.label}": row.get(c.key) for c in ours})
            merged.update({k: v for k, v in row.items() if k.startswith("paper_") and merged.get(k) is None})
    return Table(columns + list(paper_columns.values()), list(rows.values()))


def claims_table(folders: Sequence[Folder]) -> tuple[list[str], list[dict[str, Any]]]:
    """(profile labels, one row per claim of the paper): the claim, its source and its verdict and
    detail under each profile ('not run' where a profile has no cell of it)."""
    labels = [f.label for f in folders]
    rows: dict[str, dict[str, Any]] = {}
    for f in folders:
        for rep in f.reports.values():
            for c in rep.claims:
                row = rows.setdefault(c.id, {"id": c.id, "paper": c.paper, "source": c.source, "study": rep.name})
                row[f.label] = c
    return labels, list(rows.values())


def _verdict_cell(claim: Claim | None) -> str:
    if claim is None:
        return "<td class='tie'>not run</td>"
    cls = claim.verdict.replace(" ", "-")
    return f"<td style='text-align:left'><b class='{cls}'>{html.escape(claim.verdict)}</b><br><small>" \
           f"{html.escape(claim.detail)}</small></td>"


def _rel(target: Path, start: Path) -> str:
    return os.path.relpath(target, start).replace(os.sep, "/")


def render(root: Path, to: Path | None = None) -> dict[str, Any]:
    """Write ``to`` (default ``root/report``)/index.html over every study folder under ``root``."""
    root = Path(root)
    to = Path(to or root / "report")
    to.mkdir(parents=True, exist_ok=True)
    folders = load_folders(root)
    paper = paper_values()
    esc = html.escape
    # the paper's order, whichever folder ran a study first (Table I ran under `hardware` only)
    from connector_bc.experiments.studies import PAPER_ORDER

    found = list(dict.fromkeys(n for f in folders for n in f.reports))
    names = sorted(found, key=lambda n: (PAPER_ORDER.index(n) if n in PAPER_ORDER else len(PAPER_ORDER), found.index(n)))
    parts = ["<!doctype html><html><head><meta charset='utf-8'><title>connector-bc: the whole paper in the twin"
             f"</title><style>{PAGE_CSS}</style></head><body>", "<h1>The paper's studies in the twin, profile by profile</h1>",
             "<p>Every number below is rendered from the cell results of the folders listed here; each folder's "
             "own report has the full tables, the commands and the notes.</p><ul>"]
    for f in folders:
        own = f.path / "report" / "index.html"
        first = next(iter(f.reports.values()))
        parts.append(f"<li><b>{esc(f.label)}</b>: <a href='{esc(_rel(own, to))}'>{esc(str(f.path))}</a> "
                     f"— {esc(first.manifest['header'][0]) if first.manifest.get('header') else ''}</li>")
    parts.append("</ul><p><a href='#claims'>The summary of claims</a> is at the end.</p>")
    for name in names:
        present = [f for f in folders if name in f.reports]
        rep = present[0].reports[name]
        source = paper.get(rep.manifest["source"], {}) if rep.manifest["source"] != "claims" else {}
        parts.append(f"<h2 id='{esc(name)}'>{esc(rep.title)}" + (f" ({esc(source['name'])})" if source else "") + "</h2>")
        status = "; ".join(f"{f.label}: {f.reports[name].manifest['cells_done']}/{f.reports[name].manifest['cells_total']} cells"
                           + ("" if f.reports[name].manifest.get("complete") else " (incomplete)") for f in present)
        missing = [f.label for f in folders if name not in f.reports]
        parts.append(f"<p>{esc(status)}" + (f"; not run under {esc(', '.join(missing))}" if missing else "") + "</p>")
        for f in present:  # stale images or another demonstrator: said beside the numbers, as in the folder's report
            for note in (f.reports[name].demonstrator_note, f.reports[name].coverage_note):
                if note:
                    parts.append(f"<div class='header'><b>{esc(f.label)}:</b> {esc(note)}</div>")
        if name not in UNMERGED:
            parts.append(merged_table(name, folders).html())
        for f in present:
            fig = f.reports[name].figure
            if fig is not None:
                parts.append(f"<p><b>{esc(f.label)}</b><br><img src='{esc(_rel(fig, to))}' alt='{esc(name)} {esc(f.label)}'></p>")
    baselines = load_baselines(root)
    if baselines:
        parts.append("<h2 id='baselines'>Rule-based baselines: stride, tuned stride and spiral search</h2>"
                     f"<p>{esc(', '.join(f'{label}: {len(r)} evaluations' for label, r in baselines.items()))}, the same "
                     "test poses per connector and setup (<code>python -m connector_bc.experiments.baseline_results --realism P "
                     f"--json {esc(str(Path(root) / BASELINES_FOLDER))}/P.json</code>); a tuned stride search is tuned "
                     "under its own profile.</p>")
        parts.append(baselines_table(baselines).html())
    points, mae = fidelity({f.label: f.reports for f in folders}, baselines)
    parts.append("<h2 id='fidelity'>Fidelity: how close each profile comes to the paper</h2><p>The mean absolute "
                 "error of μ_SR against the paper's points, on the calibration set (Fig. 3 and Fig. 4, what a profile "
                 f"may be tuned on) and on the held-out set (Tables II-IV and the stride search); aim ≤ {MAE_AIM:.0f} "
                 "points on both (issue 37; experiments/fidelity.py).</p>" + mae.html() + points.html())
    labels, claims = claims_table(folders)
    parts.append("<h2 id='claims'>Summary: does each claim of the paper hold in the twin?</h2><table><thead><tr>"
                 "<th>claim (source)</th>" + "".join(f"<th>{esc(label)}</th>" for label in labels) + "</tr></thead><tbody>")
    for row in claims:
        parts.append(f"<tr><td style='text-align:left'>{esc(row['paper'])} <i>({esc(row['source'])}, {esc(row['study'])})</i></td>"
                     + "".join(_verdict_cell(row.get(label)) for label in labels) + "</tr>")
    parts.append("</tbody></table></body></html>")
    index = to / "index.html"
    index.write_text("\n".join(parts))
    claims_md = claims_markdown(labels, claims)
    (to / "claims.md").write_text(claims_md)
    (to / "fidelity.md").write_text(fidelity_markdown(points, mae) + "\n## The verdict on each claim of the paper\n\n"
                                    + claims_md)
    return {"index": index, "folders": folders, "claims": claims, "labels": labels, "baselines": baselines,
            "fidelity": (points, mae)}


def claims_markdown(labels: Sequence[str], claims: Sequence[Mapping[str, Any]]) -> str:
    """The summary of claims as a markdown table (what the README quotes), verdicts only."""
    lines = ["| claim of the paper (source) | " + " | ".join(f"`{label}`" for label in labels) + " |",
             "|---|" + "---|" * len(labels)]
    for row in claims:
        verdicts = [row[label].verdict if label in row else "not run" for label in labels]
        lines.append(f"| {row['paper']} ({row['source']}) | " + " | ".join(verdicts) + " |")
    return "\n".join(lines) + "\n"


__all__ = ["claims_markdown", "claims_table", "load_folders", "merged_table", "render", "study_folders"]
