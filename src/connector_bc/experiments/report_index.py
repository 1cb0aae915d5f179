"""The HTML index of a study folder (``report/index.html``): every claim's verdict first, then
each study's table, figure and notes. ``paper_report.py`` draws the whole-paper page with the
same style sheet.
"""

from __future__ import annotations

import html
from collections.abc import Mapping, Sequence
from typing import Any

from connector_bc.experiments.report_tables import StudyReport


PAGE_CSS = """body{font-family:sans-serif;max-width:1100px;margin:2em auto;padding:0 1em;color:#222}
table{border-collapse:collapse;font-size:13px;margin:1em 0}td,th{border:1px solid #ccc;padding:3px 7px;text-align:right}
td:first-child,th:first-child{text-align:left}th{background:#eef}.header{background:#fff6dd;padding:.5em 1em;
font-size:13px}.holds{color:#176}.does-not-hold{color:#a22}.partly{color:#a60}.tie{color:#666}img{max-width:100%}"""


def index_html(reports: Sequence[StudyReport], paper: Mapping[str, Any]) -> str:
    esc = html.escape
    parts = ["<!doctype html><html><head><meta charset='utf-8'><title>connector-bc: the paper's studies in the twin"
             f"</title><style>{PAGE_CSS}</style></head><body>",
             "<h1>The paper's studies in the MuJoCo twin</h1>"]
    if reports:
        parts.append("<div class='header'>" + "<br>".join(esc(x) for x in reports[0].manifest["header"]) + "</div>")
    parts.append("<h2>Does the finding hold in the twin?</h2><ul>")
    for rep in reports:
        for c in rep.claims:
            cls = c.verdict.replace(" ", "-")
            parts.append(f"<li><b class='{cls}'>{esc(c.verdict)}</b> — {esc(c.paper)} <i>({esc(c.source)}, "
                         f"{esc(rep.name)})</i><br>Twin: {esc(c.detail)}</li>")
    parts.append("</ul>")
    for rep in reports:
        m = rep.manifest
        source = paper.get(m["source"], {}) if m["source"] != "claims" else {}
        parts.append(f"<h2 id='{esc(rep.name)}'>{esc(rep.title)}" + (f" ({esc(source['name'])})" if source else "")
                     + "</h2>")
        if m["header"] != reports[0].manifest["header"]:
            parts.append("<div class='header'>" + "<br>".join(esc(x) for x in m["header"]) + "</div>")
        if rep.demonstrator_note:
            parts.append(f"<div class='header'><b>Demonstrator:</b> {esc(rep.demonstrator_note)}</div>")
        parts.append(f"<p>Command: <code>{esc(m.get('command') or '')}</code><br>Cells {m['cells_done']}/"
                     f"{m['cells_total']}{'' if m.get('complete') else ' (incomplete)'}; updated {esc(m['updated'])}"
                     + (f"<br>Paper setting: {esc(source.get('setting', ''))}" if source else "") + "</p>")
        parts.append(rep.table.html())
        if rep.figure is not None:
            parts.append(f"<p><img src='{esc(rep.figure.name)}' alt='{esc(rep.name)}'><br><a href="
                         f"'{esc(rep.figure.with_suffix('.pdf').name)}'>PDF</a> · <a href='{esc(rep.name)}.csv'>CSV</a>"
                         "</p>")
        else:
            parts.append(f"<p><a href='{esc(rep.name)}.csv'>CSV</a></p>")
        parts += ["<ul>"] + [f"<li>{esc(n)}</li>" for n in rep.notes] + ["</ul>"]
    parts.append("</body></html>")
    return "\n".join(parts)
