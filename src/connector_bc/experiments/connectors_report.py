"""The page of Table IV (``connectors``): per connector the success, the demonstrator's and BC's
times and the tolerance, twin beside paper, with its two claims: high success on every connector,
BC a little slower than the demonstrations.
"""

from __future__ import annotations

from collections.abc import Mapping
from pathlib import Path
from typing import Any

import numpy as np

from connector_bc.experiments.report_tables import (CONTROL_HZ, Claim, Column, StudyReport, Table, _claim, _complete,
                                                    _expected_seeds, _num, _seeds, _text)
from connector_bc.experiments.studies import group_results, summarize


def report_connectors(manifest, results, paper, out: Path) -> StudyReport:
    from connector_bc.connectors import load_connector

    t4 = paper["table_4"]
    expected = _expected_seeds(manifest)
    groups = {c: summarize(rs) for (c,), rs in group_results(manifest["entries"], results, ("row",)).items()}
    names = sorted(groups, key=lambda c: (c not in t4["rows"], c))  # A-D as the paper, then the car door

    def steps(v: float | None) -> str:
        return "—" if v is None else f"{v / CONTROL_HZ:.2f} ({v:.0f})"

    metrics = [("μ_SR", lambda s, c: _num(1)(s.get("mu_sr")), lambda p: _num(1)(p.get("mu_sr"))),
               ("σ_SR", lambda s, c: _num(2)(s.get("sigma_sr")), lambda p: _num(2)(p.get("sigma_sr"))),
               ("t_demonstrator s (steps)", lambda s, c: steps(s.get("mean_steps_demos")),
                lambda p: f"{p['t_human_s']:.2f} ({p['t_human_steps']})" if p else "—"),
               ("t_bc s (steps)", lambda s, c: steps(s.get("mean_steps_bc")),
                lambda p: f"{p['t_bc_s']:.2f} ({p['t_bc_steps']})" if p else "—"),
               ("Tolerance (mm)", lambda s, c: f"{load_connector(c).tolerance.lateral_range * 1e3:g}",
                lambda p: _text(p.get("tolerance_mm")) if p else "—"),
               ("seeds", lambda s, c: _seeds(s, expected), lambda p: "3")]
    columns = [Column("metric", "")]
    for c in names:
        columns += [Column(f"{c}", f"{c} (twin)"), Column(f"paper_{c}", f"{c} (paper)")]
    rows = []
    for label, twin, pap in metrics:
        row: dict[str, Any] = {"metric": label}
        for c in names:
            row[c] = twin(groups[c], c)
            row[f"paper_{c}"] = pap(t4["rows"].get(c, {}))
        rows.append(row)
    table = Table(columns, rows)
    notes = ["Times on successful trials at 20 Hz; t_demonstrator is the mean length of the training "
             "demonstrations (the scripted human-like expert), t_bc of the successful BC trials."]
    claims = [_claim_connectors(paper, groups), _claim_speed(paper, groups)]
    return StudyReport("connectors", manifest["title"], manifest, table, None, notes, claims)


def _split_paper_rows(paper, values: Mapping[str, float]) -> tuple[dict[str, float], dict[str, float]]:
    """(the rows to judge, the rows shown beside them). The paper's means (92.8 %, 1.10) are over its
    Table IV rows A-D, so ours are too, and the car door is shown beside them; a study without A-D
    (the tiny scale) is judged on what it has."""
    rows = paper["table_4"]["rows"]
    judged = {c: v for c, v in values.items() if c in rows}
    if not judged:
        return dict(values), {}
    return judged, {c: v for c, v in values.items() if c not in rows}


def _beside(extra: Mapping[str, float], fmt: str) -> str:
    return "".join(f"; {c}, not in the paper's table: {format(v, fmt)}" for c, v in extra.items())


def _claim_connectors(paper, groups) -> Claim:
    done = _complete(groups)
    if len(done) < len(groups) or not done:
        return _claim(paper, "connectors_high", "not enough cells", f"{len(done)}/{len(groups)} connectors done.")
    mus, extra = _split_paper_rows(paper, {c: s["mu_sr"] for c, s in done.items()})
    mean = float(np.mean(list(mus.values())))
    verdict = "holds" if min(mus.values()) >= 85 else ("partly" if mean >= 85 else "does not hold")
    return _claim(paper, "connectors_high", verdict,
                  "μ_SR " + ", ".join(f"{c} {v:.1f}" for c, v in mus.items())
                  + f" % (mean {mean:.1f} % against the paper's {paper['table_4']['mean_mu_sr']:.1f} %"
                  + f"{_beside(extra, '.1f')};"
                  " holds when every connector is >= 85 %).")


def _claim_speed(paper, groups) -> Claim:
    ratios = {c: s["mean_steps_bc"] / s["mean_steps_demos"] for c, s in _complete(groups).items()
              if s.get("mean_steps_bc") and s.get("mean_steps_demos")}
    if not ratios:
        return _claim(paper, "bc_slower_than_demos", "not enough cells", "no successful BC trials yet.")
    judged, extra = _split_paper_rows(paper, ratios)
    mean = float(np.mean(list(judged.values())))
    return _claim(paper, "bc_slower_than_demos", "holds" if 1.0 < mean <= 1.5 else "does not hold",
                  "t_bc / t_demonstrator " + ", ".join(f"{c} {r:.2f}" for c, r in judged.items())
                  + f" (mean {mean:.2f}; the paper's is 1.10{_beside(extra, '.2f')};"
                  " holds for a mean in (1, 1.5]).")
