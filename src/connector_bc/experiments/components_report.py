"""The pages of Tables I-III: one row per vision backbone (``backbones``), sensor backbone
(``sensor``) or action head (``heads``), each beside the paper's row of the same name, with the
paper's claims on them: CNNs beat transformers (Table I), feedforward is best (Tables II and III).
"""

from __future__ import annotations

import math
from collections.abc import Callable, Mapping, Sequence
from pathlib import Path
from typing import Any

from connector_bc.experiments.report_tables import (Claim, Column, StudyReport, Table, _claim, _expected_seeds, _int,
                                                    _interval, _num, _seeds, _text, paired_note)
from connector_bc.experiments.studies import group_results, summarize


def _row_study(manifest, results, paper_table, order: Sequence[str] | None, row_key: str = "row",
               label_of: Callable[[str], str] | None = None) -> tuple[list[dict[str, Any]], dict[str, dict]]:
    """Rows of a 'one config per row' study: twin summary + the paper's row where one matches."""
    groups = group_results(manifest["entries"], results, (row_key,))
    expected = _expected_seeds(manifest)
    rows, summaries = [], {}
    for (name,), rs in groups.items():
        s = summarize(rs)
        summaries[name] = s
        rows_ = paper_table["rows"] if paper_table else {}
        p = rows_.get(name) or rows_.get(str(name).split(" / ")[0], {})  # "resnet18 / 64px" is Table I's ResNet18
        rows.append({"model": label_of(name) if label_of else name, "key": name, "seeds": _seeds(s, expected),
                     **{k: s.get(k) for k in ("mu_sr", "sigma_sr", "ci95", "mse", "n_params", "t_inf_max_ms",
                                              "latency_device", "seconds_per_epoch", "seconds_per_cell")},
                     "best_epochs": ", ".join(map(str, s.get("best_epochs") or [])) or None,
                     "n_params_m": None if s.get("n_params") is None else s["n_params"] / 1e6,
                     **{f"paper_{k}": p.get(k) for k in ("mu_sr", "sigma_sr", "mse", "n_params", "n_params_m",
                                                         "t_inf_max_ms")},
                     "paper_label": p.get("label")})
    if order is not None:
        rank = {n: i for i, n in enumerate(order)}
        rows.sort(key=lambda r: rank.get(r["key"], len(rank)))
    else:
        rows.sort(key=lambda r: -(r["mu_sr"] if r["mu_sr"] is not None else -1))
    return rows, summaries


def report_backbones(manifest, results, paper, out: Path) -> StudyReport:
    rows, summaries = _row_study(manifest, results, paper["table_1"], None)
    # A row without a finished cell is a compute budget left unspent, not a 0 %: list it, don't print it.
    not_run = [r["model"] for r in rows if r["mu_sr"] is None]
    rows = [r for r in rows if r["mu_sr"] is not None]
    table = Table([
        Column("model", "Model"), Column("mu_sr", "μ_SR", _num(1)), Column("sigma_sr", "σ_SR", _num(2)),
        Column("ci95", "95 % CI (pooled)", _interval),
        Column("mse", "MSE", _num(4)), Column("n_params_m", "n_θ (M)", _num(3)),
        Column("t_inf_max_ms", "t_inf,max (ms)", _num(2)), Column("seconds_per_epoch", "train s / epoch", _num(0)),
        Column("seconds_per_cell", "s / cell", _num(0)), Column("best_epochs", "selected epoch per seed", _text),
        Column("seeds", "seeds"),
        Column("paper_mu_sr", "paper μ_SR", _num(1)), Column("paper_sigma_sr", "paper σ_SR", _num(2)),
        Column("paper_mse", "paper MSE", _num(4)), Column("paper_n_params_m", "paper n_θ (M)", _num(1)),
        Column("paper_t_inf_max_ms", "paper t_inf,max (ms)", _num(2)),
    ], rows)  # fmt: skip
    devices = sorted({r["latency_device"] for r in rows if r.get("latency_device")})
    best = max(paper["table_1"]["rows"].items(), key=lambda kv: kv[1]["mu_sr"])
    notes = [f"t_inf,max: the worst of {manifest['scale']['latency_steps']} batch-1 select_action steps per cell, "
             f"max over seeds, on {', '.join(devices) or 'the cell device'} (the cell's worker, under its load).",
             "s / cell: the mean wall time of one cell (collect its share, train, evaluate, time latency) on "
             "its worker; train s / epoch: the mean epoch time. Selected epoch: the checkpoint that the "
             f"selection ({manifest['scale'].get('select_by', 'val-mse')}) kept, of {manifest['scale']['epochs']}; "
             "an early one means the validation loss rose from there.",
             f"The paper's best row: {best[1]['label']} μ_SR {best[1]['mu_sr']}, σ_SR {best[1]['sigma_sr']}, "
             f"MSE {best[1]['mse']}."]
    if any(str(r["key"]).startswith("efficientnet_lite0") for r in rows):
        from connector_bc.experiments.pretrained_report import NOT_IN_TABLE1

        notes.append(NOT_IN_TABLE1)
    coverage = f"Not run (no finished cell): {', '.join(not_run)}." if not_run else ""
    if coverage:
        notes.append(coverage)
    notes += [n for n in (paired_note(manifest, results),) if n]
    claims = [_claim_cnn_transformer(paper, summaries)]
    return StudyReport("backbones", manifest["title"], manifest, table, None, notes, claims, coverage_note=coverage)


def _claim_cnn_transformer(paper, summaries: Mapping[str, Mapping[str, Any]]) -> Claim:
    fam = paper["table_1"]["families"]
    transformers = [n for n in summaries if n.split(" / ")[0] in fam["transformer"] and summaries[n].get("n")]
    cnns = [n for n in summaries if n.split(" / ")[0] not in fam["transformer"] + fam["convnext"]
            and summaries[n].get("n")]
    if not transformers or not cnns:
        return _claim(paper, "cnn_beats_transformer", "not enough cells",
                      "no transformer backbone in this scale's table (tested at --scale paper only).")
    best_cnn = max(summaries[n]["mu_sr"] for n in cnns)
    best_tf = max(summaries[n]["mu_sr"] for n in transformers)
    ratio = best_cnn / best_tf if best_tf > 0 else math.inf
    return _claim(paper, "cnn_beats_transformer", "holds" if ratio >= 2 else "does not hold",
                  f"best CNN μ_SR {best_cnn:.1f} % vs best transformer {best_tf:.1f} % (ratio {ratio:.1f}; "
                  f"holds at >= 2x).")


def _component_table(paper_table) -> Table:
    return Table([
        Column("model", "Model"), Column("mu_sr", "μ_SR", _num(1)), Column("sigma_sr", "σ_SR", _num(2)),
        Column("ci95", "95 % CI (pooled)", _interval),
        Column("mse", "MSE", _num(4)), Column("n_params", "n_θ", _int), Column("seeds", "seeds"),
        Column("paper_mu_sr", "paper μ_SR", _num(1)), Column("paper_sigma_sr", "paper σ_SR", _num(2)),
        Column("paper_mse", "paper MSE", _num(4)), Column("paper_n_params", "paper n_θ", _int),
    ])  # fmt: skip


def _claim_best(paper, cid: str, summaries, margin: float, expected: int = 1) -> Claim:
    """"Feedforward is best (by ``margin`` points)": judged once every row has its ``expected``
    seeds. A lead no larger than the standard error of the difference of the two means over seeds
    is a tie: with 3 seeds a one-point lead does not rank two rows."""
    done = {n: s for n, s in summaries.items() if s.get("n", 0) >= expected}
    if "feedforward" not in done or len(done) < max(len(summaries), 2):
        missing = [f"{n} {summaries[n].get('n', 0)}/{expected} seeds" for n in summaries if n not in done]
        return _claim(paper, cid, "not enough cells", f"{len(done)}/{len(summaries)} rows done"
                      + (f" ({', '.join(missing)})" if missing else "") + ".")
    ff = done["feedforward"]
    rival, other = max(((n, s) for n, s in done.items() if n != "feedforward"), key=lambda t: t[1]["mu_sr"])
    lead = ff["mu_sr"] - other["mu_sr"]
    se = math.sqrt(sum(s.get("sigma_sr", 0.0) ** 2 / s["n"] for s in (ff, other)))
    if abs(lead) <= se:
        # the twin's seeds do not separate them (at 100 % both, se = 0: an exact tie)
        verdict = "tie"
    elif lead >= margin and lead > 0:
        verdict = "holds"
    elif lead > 0:
        verdict = "partly"
    else:
        verdict = "does not hold"
    extra = f"; the claim needs a {margin:.0f}-point lead" if margin else ""
    return _claim(paper, cid, verdict, f"feedforward μ_SR {ff['mu_sr']:.1f} % vs best other ({rival}) "
                  f"{other['mu_sr']:.1f} %: a lead of {lead:+.1f} points, standard error {se:.1f} over seeds"
                  f"{' (a tie: within it)' if verdict == 'tie' else ''}{extra}.")


def _report_component(name: str, table_key: str, claim_id: str, margin: float):
    """Tables II and III: one row per sensor backbone / action head, and the "feedforward is best" claim."""

    def report(manifest, results, paper, out: Path) -> StudyReport:
        paper_table = paper[table_key]
        rows, summaries = _row_study(manifest, results, paper_table, list(paper_table["rows"]),
                                     label_of=lambda n: paper_table["rows"].get(n, {}).get("label", n))
        table = _component_table(paper_table)
        table.rows = rows
        claims = [_claim_best(paper, claim_id, summaries, margin, _expected_seeds(manifest))]
        notes = ["95 % CI: the Wilson interval of the seeds' pooled successes."]
        notes += [n for n in (paired_note(manifest, results),) if n]
        return StudyReport(name, manifest["title"], manifest, table, None, notes, claims)

    return report


report_sensor = _report_component("sensor", "table_2", "sensor_feedforward_best", 0.0)
report_heads = _report_component("heads", "table_3", "head_feedforward_best", 10.0)
