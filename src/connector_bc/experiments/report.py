"""The study report: per study a markdown table in the paper's layout with the paper's numbers in
side columns, a CSV, and the figure (PNG + PDF) drawn like the paper's; one HTML page with all of
them and a "does the finding hold in the twin?" line per paper claim, computed from the cells.

Everything is rendered from ``OUT/studies/<name>.json`` (the manifests) and ``OUT/cells/*.json``,
so a report can be drawn at any time, also from a study that is still running (missing cells
show as their count, e.g. ``2/3 seeds``).
"""

from __future__ import annotations

import html
import math
from collections import Counter
from collections.abc import Callable, Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np

from connector_bc.experiments.budget_report import report_budget
from connector_bc.experiments.cells import load_results, stable_hash
from connector_bc.experiments.realism_report import report_realism
# the shared pieces of every page, re-exported here for the modules and tests that import them from this one
from connector_bc.experiments.report_tables import (BLUE, CONTROL_HZ, GREEN, Claim, Column, StudyReport, Table, _claim,
                                                    _expected_seeds, _figure, _int, _interval, _num, _realism_note,
                                                    _seeds, _text, _xy_report, paired_note, paired_outcomes,
                                                    paired_test, paper_values, spearman)
from connector_bc.experiments.studies import PAPER_ORDER, group_results, summarize


# --- per study -------------------------------------------------------------------------------------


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


def report_history_horizon(manifest, results, paper, out: Path) -> StudyReport:
    fig3 = paper["figure_3"]
    expected = _expected_seeds(manifest)
    groups = group_results(manifest["entries"], results, ("curve", "x"))
    curves: dict[str, dict[int, dict]] = {"history": {}, "horizon": {}}
    for (curve, x), rs in groups.items():
        curves[curve][x] = summarize(rs)
    paper_k = dict(zip(fig3["history"]["k"], fig3["history"]["mu_sr"], strict=True))
    paper_h = dict(zip(fig3["horizon"]["h"], fig3["horizon"]["mu_sr"], strict=True))
    best_k = manifest["derived"].get("best_k")
    xs = sorted(set(curves["history"]) | set(curves["horizon"]) | set(paper_k))
    rows = []
    for x in xs:
        k, h = curves["history"].get(x, {}), curves["horizon"].get(x, {})
        rows.append({"x": x, "mu_sr_k": k.get("mu_sr"), "sigma_sr_k": k.get("sigma_sr"), "mse_k": k.get("mse"),
                     "seeds_k": _seeds(k, expected) if x in curves["history"] else "—",
                     "paper_mu_sr_k": paper_k.get(x),
                     "mu_sr_h": h.get("mu_sr"), "sigma_sr_h": h.get("sigma_sr"), "mse_h": h.get("mse"),
                     "seeds_h": _seeds(h, expected) if x in curves["horizon"] else "—",
                     "paper_mu_sr_h": paper_h.get(x)})
    table = Table([
        Column("x", "k / h"), Column("mu_sr_k", "μ_SR (k, h = 1)", _num(1)), Column("sigma_sr_k", "σ_SR", _num(2)),
        Column("mse_k", "MSE", _num(4)), Column("seeds_k", "seeds"), Column("paper_mu_sr_k", "paper μ_SR (k)", _num(1)),
        Column("mu_sr_h", f"μ_SR (h, k = {best_k if best_k is not None else '?'})", _num(1)),
        Column("sigma_sr_h", "σ_SR", _num(2)), Column("mse_h", "MSE", _num(4)), Column("seeds_h", "seeds"),
        Column("paper_mu_sr_h", f"paper μ_SR (h, k = {fig3['best_k']})", _num(1)),
    ], rows)  # fmt: skip

    def draw(ax) -> None:
        for curve, color, marker, label, pdata in (
            ("history", BLUE, "o", "History length", paper_k), ("horizon", GREEN, "s", "Prediction horizon", paper_h)
        ):
            pts = sorted((x, s["mu_sr"]) for x, s in curves[curve].items() if s.get("n"))
            if pts:
                ax.plot(*zip(*pts, strict=True), color=color, marker=marker, markersize=5, linewidth=1.5,
                        label=f"{label} (twin)")
            ax.plot(list(pdata), list(pdata.values()), color=color, marker=marker, markersize=3, linestyle=":",
                    linewidth=1, alpha=0.5, label=f"{label} (paper)")
        ax.set_xlim(0.55, 10.45)
        ax.set_ylim(0, 100)
        ax.set_xlabel("History length $k$ / Prediction horizon $h$")
        ax.set_ylabel(r"Mean success rate $\mu_{SR}$")
        ax.legend(loc="lower right", fontsize=8)

    png = _figure(out / "history-horizon", draw, (6.4, 3.4))
    notes = [f"Stage 1: k sweep at h = 1; stage 2: h sweep at the best k = {best_k} (highest μ_SR, ties to the "
             f"larger k). The paper chose k = {fig3['best_k']}."]
    claims = [_claim_history(paper, curves["history"]), _claim_horizon(paper, curves["horizon"])]
    return StudyReport("history-horizon", manifest["title"], manifest, table, png, notes, claims)


def _complete(points: Mapping[Any, Mapping[str, Any]]) -> dict[Any, Mapping[str, Any]]:
    return {x: s for x, s in points.items() if s.get("n")}


def _claim_history(paper, points) -> Claim:
    pts = _complete(points)
    if len(pts) < 3 or min(pts) != min(points) or max(pts) != max(points):
        return _claim(paper, "history_helps", "not enough cells",
                      f"{len(pts)}/{len(points)} k values done (needs 3 or more, with the smallest and largest).")
    ks = sorted(pts)
    mu = [pts[k]["mu_sr"] for k in ks]
    rho = spearman(ks, mu)
    gap = max(mu) - mu[0]
    ok = gap >= 10 and rho > 0
    return _claim(paper, "history_helps", "holds" if ok else "does not hold",
                  f"μ_SR(k = {ks[0]}) = {mu[0]:.1f} %, best {max(mu):.1f} % (gap {gap:.1f} points), Spearman ρ(k, "
                  f"μ_SR) = {rho:.2f} (holds when the gap is >= 10 points and ρ > 0).")


def _claim_horizon(paper, points) -> Claim:
    pts = _complete(points)
    if len(pts) < 2:
        return _claim(paper, "horizon_flat", "not enough cells", f"{len(pts)} h values done.")
    mu = [s["mu_sr"] for s in pts.values()]
    spread = max(mu) - min(mu)
    return _claim(paper, "horizon_flat", "holds" if spread <= 10 else "does not hold",
                  f"μ_SR over h in {min(mu):.1f}-{max(mu):.1f} % (spread {spread:.1f} points; the paper's is 6.7; "
                  f"holds at <= 10).")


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


def report_demos(manifest, results, paper, out: Path) -> StudyReport:
    fig4 = paper["figure_4"]
    expected = _expected_seeds(manifest)
    bc = [e for e in manifest["entries"] if "x" in e["role"]]
    groups = {x: summarize(rs) for (x,), rs in group_results(bc, results, ("x",)).items()}
    base_entries = [e for e in manifest["entries"] if "baseline" in e["role"]]
    baseline = summarize([results[e["key"]] for e in base_entries if e["key"] in results])
    policy = base_entries[0]["role"]["baseline"] if base_entries else None
    paper_at = {m: i for i, m in enumerate(fig4["m_text"])}
    rows = []
    for m in sorted(groups):
        s, i = groups[m], paper_at.get(m)
        rows.append({"m": m, **{k: s.get(k) for k in ("min_sr", "median_sr", "max_sr", "mu_sr", "sigma_sr", "mse")},
                     "seeds": _seeds(s, expected),
                     "paper_min": fig4["min"][i] if i is not None else None,
                     "paper_median": fig4["median"][i] if i is not None else None,
                     "paper_max": fig4["max"][i] if i is not None else None})
    rows.append({"m": f"{policy or 'stride'} (baseline)", "mu_sr": baseline.get("mu_sr"),
                 "median_sr": baseline.get("mu_sr"), "seeds": f"{baseline.get('n', 0)}/1",
                 "paper_median": fig4["stride_search"]})
    table = Table([
        Column("m", "m"), Column("min_sr", "min SR", _num(1)), Column("median_sr", "median SR", _num(1)),
        Column("max_sr", "max SR", _num(1)), Column("mu_sr", "μ_SR", _num(1)), Column("sigma_sr", "σ_SR", _num(2)),
        Column("mse", "MSE", _num(4)), Column("seeds", "seeds"), Column("paper_min", "paper min", _num(1)),
        Column("paper_median", "paper median", _num(1)), Column("paper_max", "paper max", _num(1)),
    ], rows)  # fmt: skip

    def draw(ax) -> None:
        pts = sorted((m, s) for m, s in groups.items() if s.get("n"))
        if pts:
            ms = [m for m, _ in pts]
            ax.fill_between(ms, [s["min_sr"] for _, s in pts], [s["max_sr"] for _, s in pts], color=BLUE, alpha=0.12,
                            linewidth=0, label="Min–Max range (twin)")
            ax.plot(ms, [s["median_sr"] for _, s in pts], color=BLUE, marker="o", markersize=6, linewidth=1.5,
                    label="Median (twin)")
        ax.plot(fig4["m_text"], fig4["median"], color=BLUE, marker="o", markersize=3, linestyle=":", linewidth=1,
                alpha=0.5, label="Median (paper)")
        if baseline.get("n"):
            ax.axhline(baseline["mu_sr"], color=GREEN, linestyle="--", linewidth=1.8,
                       label=f"Stride search ({policy}, twin)")
        ax.axhline(fig4["stride_search"], color=GREEN, linestyle=":", linewidth=1, alpha=0.5,
                   label="Stride search (paper)")
        ax.set_xlim(-4.5, 314.5)
        ax.set_ylim(0, 105)
        ax.set_xlabel("Number of demonstrations $m$")
        ax.set_ylabel(r"Mean success rate $\mu_{\mathrm{SR}}$")
        ax.legend(loc="lower right", fontsize=7, framealpha=0.8)

    png = _figure(out / "demos", draw, (6.4, 3.4))
    notes = ["min, median and max of the per-seed success rates; the baseline runs once on the same J test poses.",
             "The paper's text trains m in {10, 25, 50, 75, ...}; its figure's data sit at x = 10, 30, 50, 70: the "
             "paper columns are matched by position."]
    if policy == "stride":
        notes.append("No tuned stride config shipped for this connector and setup when the cell was planned, so "
                     "the baseline is the default stride search.")
    claims = [_claim_demos(paper, groups), _claim_stride(paper, groups, baseline)]
    return StudyReport("demos", manifest["title"], manifest, table, png, notes, claims)


def _claim_demos(paper, groups) -> Claim:
    pts = _complete(groups)
    if len(pts) < 3:
        return _claim(paper, "demos_more_is_better", "not enough cells",
                      f"{len(pts)}/{len(groups)} m values done (needs 3).")
    ms = sorted(pts)
    med = [pts[m]["median_sr"] for m in ms]
    rho = spearman(ms, med)
    if math.isnan(rho):  # every median equal (the twin's ceiling): no trend to rank
        return _claim(paper, "demos_more_is_better", "does not hold",
                      f"median SR {med[0]:.1f} % at every m done ({', '.join(map(str, ms))}): flat, so ρ is undefined.")
    ok = rho > 0 and med[-1] > med[0]
    return _claim(paper, "demos_more_is_better", "holds" if ok else "does not hold",
                  f"median SR {med[0]:.1f} % at m = {ms[0]} → {med[-1]:.1f} % at m = {ms[-1]}, Spearman ρ(m, median) "
                  f"= {rho:.2f}.")


def _claim_stride(paper, groups, baseline) -> Claim:
    big = {m: s for m, s in _complete(groups).items() if m >= 200}
    if not big or not baseline.get("n"):
        return _claim(paper, "demos_beat_stride", "not enough cells", "needs m >= 200 and the stride baseline.")
    beats = {m: s["median_sr"] > baseline["mu_sr"] for m, s in big.items()}
    detail = ", ".join(f"m = {m}: {big[m]['median_sr']:.1f} %" for m in sorted(big))
    return _claim(paper, "demos_beat_stride", "holds" if all(beats.values()) else "does not hold",
                  f"stride search {baseline['mu_sr']:.1f} %; BC median {detail}.")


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


def _describe(config: Mapping[str, Any]) -> str:
    d = config["data"]
    if config["kind"] != "bc":
        return f"{config['policy']} {d['connector']}"
    parts = [config["vision"] + (f"/{config['readout']}" if config.get("readout") else ""), config["sensor"],
             config["head"], f"k{config['history']} h{config['horizon']}", d["connector"]]
    if config.get("max_demos"):
        parts.append(f"m{config['max_demos']}")
    return " ".join(parts)


def _profile_values(data: Mapping[str, Any]) -> str:
    """A dataset's profile by its values (a name's defaults may move, and a spelled-out spec of equal
    values is the same profile)."""
    return data.get("realism_values") or data.get("realism", "ideal")


def _dataset_label(data: Mapping[str, Any]) -> str:
    # The profile names the data too: under another profile the validation demos differ, so their MSEs do not compare.
    realism = _profile_values(data)
    return (f"{data['connector']}/{data['setup']} {data['grid'].replace(',', 'x')} {data['image_size']}px N={data['val']}"
            + ("" if realism == "ideal" else f" {realism}"))


def report_mse_vs_success(manifest, results, paper, out: Path) -> StudyReport:
    groups: dict[str, list[dict]] = {}
    for r in results.values():
        # the paper's claim is about its network: ACT's and Diffusion Policy's cells (policies study)
        # report another quantity as val MSE (the z = 0 chunk's, a sampled chunk's), so they stay out
        if r["kind"] == "bc" and r["config"].get("policy", "bc") == "bc":
            group = {k: v for k, v in r["config"].items() if k != "seed"}
            group["data"] = {**group["data"], "realism": _profile_values(group["data"])}
            groups.setdefault(stable_hash(group), []).append(r)
    rows = []
    for rs in groups.values():
        s = summarize(rs)
        rows.append({"config": _describe(rs[0]["config"]), "dataset": _dataset_label(rs[0]["config"]["data"]),
                     "mse": s["mse"], "mu_sr": s["mu_sr"], "sigma_sr": s["sigma_sr"], "seeds": str(s["n"])})
    rows.sort(key=lambda r: (r["dataset"], r["mse"]))
    table = Table([Column("config", "config (vision sensor head k h connector [m])"), Column("dataset", "dataset"),
                   Column("mse", "MSE", _num(4)), Column("mu_sr", "μ_SR", _num(1)), Column("sigma_sr", "σ_SR", _num(2)),
                   Column("seeds", "seeds")], rows)
    datasets = sorted({r["dataset"] for r in rows}, key=lambda d: -sum(r["dataset"] == d for r in rows))

    def draw(ax) -> None:
        import matplotlib

        colors = [BLUE, GREEN, *matplotlib.colormaps["tab10"].colors]
        for dataset, color in zip(datasets, colors, strict=False):
            pts = [(r["mse"], r["mu_sr"]) for r in rows if r["dataset"] == dataset]
            ax.scatter(*zip(*pts, strict=True), color=color, s=22, label=dataset)
        ax.set_xlabel("Lowest validation MSE across seeds")
        ax.set_ylabel(r"Mean success rate $\mu_{SR}$")
        ax.set_ylim(-3, 103)
        if datasets:
            ax.legend(loc="best", fontsize=7)

    png = _figure(out / "mse-vs-success", draw, (5.6, 3.8))
    largest = [r for r in rows if datasets and r["dataset"] == datasets[0]]
    claims = [_claim_mse(paper, largest)]
    notes = ["One point per config (cells grouped over seeds), every BC cell under this folder. MSEs compare only "
             "on the same validation set, so the claim is judged on the dataset with the most configs"
             + (f" ({datasets[0]})." if datasets else ".")]
    return StudyReport("mse-vs-success", manifest["title"], manifest, table, png, notes, claims)


def _claim_mse(paper, rows) -> Claim:
    if len(rows) < 3:
        return _claim(paper, "mse_not_success", "not enough cells", f"{len(rows)} configs on one dataset (needs 3).")
    lowest = min(rows, key=lambda r: r["mse"])
    best = max(rows, key=lambda r: r["mu_sr"])
    rho = spearman([r["mse"] for r in rows], [r["mu_sr"] for r in rows])
    holds = best["mu_sr"] - lowest["mu_sr"] >= 10 or not (rho <= -0.7)
    return _claim(paper, "mse_not_success", "holds" if holds else "does not hold",
                  f"over {len(rows)} configs on {rows[0]['dataset']} the lowest MSE ({lowest['config']}, "
                  f"{lowest['mse']:.4f}) has μ_SR {lowest['mu_sr']:.1f} % vs the best {best['mu_sr']:.1f} % "
                  f"({best['config']}); Spearman ρ(MSE, μ_SR) = {rho:.2f} (holds unless the lowest MSE is within 10 "
                  f"points of the best and ρ <= -0.7).")


def report_calibration(manifest, results, paper, out: Path) -> StudyReport:
    return _xy_report(manifest, results, paper, out, "curve", manifest.get("title", "calibration"))


def _latency_summary(results: Sequence[Mapping[str, Any]]) -> dict[str, float | None]:
    """Inference ms over seeds: the median of the per-seed medians, the worst p99 and the worst step."""
    lat = [r["latency_ms"] for r in results if r.get("latency_ms")]
    if not lat:
        return {"inf_median_ms": None, "inf_p99_ms": None, "inf_worst_ms": None}
    return {"inf_median_ms": float(np.median([x["median"] for x in lat])),
            "inf_p99_ms": max(x["p99"] for x in lat), "inf_worst_ms": max(x["max"] for x in lat)}


def report_policies(manifest, results, paper, out: Path) -> StudyReport:
    """Issue 18: the paper's network against ACT and Diffusion Policy, one row per (connector,
    policy, m), and the demos curves of the best two (and of a third, studies.demos_curve_rows)."""
    table, figure = _policy_rows(manifest, results, out, "policies")
    derived = manifest.get("derived", {})
    best, curves = derived.get("best_two"), derived.get("curve_rows")
    notes = [_realism_note(manifest), EXECUTION_NOTE,
             "t_bc / t_demo: mean steps of successful trials over the mean steps of the training demonstrations.",
             "Inference: batch-1 select_action of the controller as executed (history, normalisation, network, "
             "execution mode), on one CPU thread of the cell's worker, under its load; median of the per-seed "
             "medians, the worst p99 and the worst step over seeds. With n:8 most steps only pop the queue, so the "
             "median is small and the worst step is one DDIM plan.",
             "Training time per epoch: the mean over epochs and seeds, on the cell's worker."]
    notes.append(f"Demos curve for the best two rows at m = 108: {', '.join(best)}." if best else
                 "Demos curve: planned once every 108-demo row is done (the best two by μ_SR over both connectors).")
    if curves and best and len(curves) > len(best):
        notes.append(f"The best two are one network's execution modes, which share its trainings, so the best row "
                     f"of another policy also has a demos curve: {', '.join(curves[len(best):])}.")
    return StudyReport("policies", manifest["title"], manifest, table, figure, notes, [])


def report_execution(manifest, results, paper, out: Path) -> StudyReport:
    """Issue 18: the paper's network (FF/FF, k = h = 10) executed first, n:2, n:5 and ensemble,
    one row per (connector, mode), from the same trained models."""
    table, _ = _policy_rows(manifest, results, out, "execution")
    notes = [_realism_note(manifest), EXECUTION_NOTE + " n:2 and n:5: two and five actions.",
             "Every mode of one seed evaluates the same trained model on the same J stored test poses (the first "
             "rows are Table IV's cells); only how the chunk is executed differs.",
             "t_bc / t_demo: mean steps of successful trials over the mean steps of the training demonstrations "
             "(issue 18's aim: a mode that keeps success at t_bc / t_demo <= 1.0).",
             "Inference: batch-1 select_action of the controller as executed, on one CPU thread of the cell's "
             "worker; with n:N most steps only pop the queue, so the median falls and the worst step is one plan."]
    return StudyReport("execution", manifest["title"], manifest, table, None, notes, [])


EXECUTION_NOTE = ("Execution (evaluate --execute): first = the paper's receding horizon, ensemble = ACT's temporal "
                  "ensembling with m = 0.01, n:8 = eight actions of each chunk, then re-plan.")


def _policy_rows(manifest, results, out: Path, name: str) -> tuple[Table, Path | None]:
    """The table of one row per (connector, row, m) in the manifest's row order, and the demos
    curves' figure where the manifest has demos curves."""
    expected = _expected_seeds(manifest)
    groups = group_results(manifest["entries"], results, ("connector", "row", "x"))
    order = list(dict.fromkeys(e["role"]["row"] for e in manifest["entries"]))
    connectors = list(dict.fromkeys(e["role"]["connector"] for e in manifest["entries"]))
    full = {c: max((x for (cc, _, x) in groups if cc == c), default=None) for c in connectors}
    rows = []
    for (connector, row, x), rs in sorted(groups.items(), key=lambda kv: (
            connectors.index(kv[0][0]), kv[0][2] != full[kv[0][0]], order.index(kv[0][1]), -kv[0][2])):
        s = summarize(rs)
        ratio = None
        if s.get("mean_steps_bc") is not None and s.get("mean_steps_demos"):
            ratio = s["mean_steps_bc"] / s["mean_steps_demos"]
        rows.append({"connector": connector, "policy": row, "m": x, "seeds": _seeds(s, expected),
                     **{k: s.get(k) for k in ("mu_sr", "sigma_sr", "n_params", "seconds_per_epoch")},
                     "t_ratio": ratio, **_latency_summary(rs)})
    table = Table([
        Column("connector", "Connector"), Column("policy", "Policy (execution)"), Column("m", "m"),
        Column("mu_sr", "μ_SR", _num(1)), Column("sigma_sr", "σ_SR", _num(2)), Column("t_ratio", "t_bc / t_demo", _num(2)),
        Column("n_params", "parameters", _int), Column("seconds_per_epoch", "train s / epoch", _num(1)),
        Column("inf_median_ms", "inference median (ms)", _num(2)), Column("inf_p99_ms", "p99 (ms)", _num(2)),
        Column("inf_worst_ms", "worst (ms)", _num(2)), Column("seeds", "seeds"),
    ], rows)  # fmt: skip
    curves: dict[tuple[str, str], list[tuple[int, dict]]] = {}
    for (connector, row, x), rs in groups.items():
        if any(e["role"].get("curve") == "demos" and e["role"]["row"] == row and e["role"]["connector"] == connector
               for e in manifest["entries"]) and rs:
            curves.setdefault((connector, row), []).append((x, summarize(rs)))
    figure = None
    if curves:
        curve_connectors = [c for c in connectors if any(cc == c for cc, _ in curves)]

        def draw(axes) -> None:  # one panel per connector, one colour per policy row
            colors = dict(zip(order, (BLUE, GREEN, "tab:orange", "tab:red")))
            styles = dict(zip(order, ("-", "--", "-.", ":")))
            for ax, connector in zip(axes, curve_connectors):
                for (cc, row), pts in sorted(curves.items(), key=lambda kv: order.index(kv[0][1])):
                    if cc != connector:
                        continue
                    pts.sort()
                    ax.errorbar([m for m, _ in pts], [s["mu_sr"] for _, s in pts],
                                yerr=[s["sigma_sr"] for _, s in pts], color=colors.get(row, "gray"),
                                linestyle=styles.get(row, "-"), marker="o", markersize=4, capsize=2, label=row)
                ax.set_title(connector, fontsize=9)
                ax.set_ylim(0, 105)
                ax.set_xlabel("Number of demonstrations $m$")
            axes[0].set_ylabel(r"$\mu_{\mathrm{SR}}$ (%, mean $\pm$ σ over seeds)")
            axes[0].legend(fontsize=7, framealpha=0.8, loc="upper left")

        figure = _figure(out / name, draw, (4.0 * len(curve_connectors), 3.6), panels=len(curve_connectors))
    return table, figure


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
}


# --- writing ----------------------------------------------------------------------------------------


def load_manifests(out: Path) -> dict[str, dict[str, Any]]:
    import json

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


def demonstrator_note(manifest: Mapping[str, Any], results: Mapping[str, Any]) -> str:
    """A line when a study's cells came from a demonstrator other than their profile's default ('' when
    not), so that results of two demonstrators are never read as one. The default depends on the
    cell's profile (``human-like-2`` when the operator factor is on)."""
    from connector_bc.demos.demonstrators import default_demonstrator
    from connector_bc.experiments.cells import cell_demonstrator
    from connector_bc.sim.realism import resolve_realism

    done = [results[e["key"]] for e in manifest["entries"] if e["key"] in results]
    versions = Counter((cell_demonstrator(r), default_demonstrator(resolve_realism(r["config"]["data"].get("realism"))))
                       for r in done)
    odd = {pair: n for pair, n in versions.items() if pair[0] != pair[1]}
    if not odd:
        return ""
    parts = [f"{n} of {len(done)} cells came from datasets of demonstrator {v}, not their profile's default {d}"
             for (v, d), n in odd.items()]
    return "; ".join(parts) + " (demos/demonstrators.py)."


def images_note(manifest: Mapping[str, Any], results: Mapping[str, Any]) -> str:
    """A line when cells were rendered with an older image pipeline than today's for their profile
    ('' when not): format 1 had the grey-level bug, format 2 an aliased ideal camera
    (sim/webcam.IMAGE_FORMAT), so those results are stale."""
    from connector_bc.experiments.cells import cell_images
    from connector_bc.sim.realism import resolve_realism
    from connector_bc.sim.webcam import image_format

    def stale(result: Mapping[str, Any]) -> int | None:
        profile = resolve_realism(result["config"]["data"].get("realism", "ideal"))
        found = cell_images(result)
        return found if found < image_format(profile.camera.enabled) else None

    done = [results[e["key"]] for e in manifest["entries"] if e["key"] in results]
    old = [f for f in (stale(r) for r in done) if f is not None]
    if not old:
        return ""
    why = {1: "format 1, whose grey conversion wrapped around in uint8 (contrast squeezed 3.4x; fixed after commit 7586d7f)",
           2: "format 2, whose ideal camera rendered aliased edges that hide a degree of yaw (fixed after commit de75930)"}
    parts = [f"{old.count(f)} with {why.get(f, f'format {f}')}" for f in sorted(set(old))]
    return (f"{len(old)} of {len(done)} cells were rendered with an older image pipeline than today's for their "
            f"profile (sim/webcam.py): {'; '.join(parts)}. Stale, kept for the record.")


def numerics_note(manifest: Mapping[str, Any], results: Mapping[str, Any]) -> str:
    """A line when cells were trained under numerics other than today's ('' when not): their keys
    stand for other arithmetic (connector_bc/numerics.py), so their numbers may not come back."""
    from connector_bc.numerics import NUMERICS_VERSION, numerics_of

    done = [results[e["key"]] for e in manifest["entries"] if e["key"] in results and results[e["key"]]["kind"] == "bc"]
    versions = Counter(numerics_of(r) for r in done)
    old = {v: n for v, n in versions.items() if v != NUMERICS_VERSION}
    if not old:
        return ""
    parts = ", ".join(f"{n} under numerics {v}" for v, n in sorted(old.items()))
    return (f"{sum(old.values())} of {len(done)} trained cells ran under other numerics than today's "
            f"{NUMERICS_VERSION} ({parts}; connector_bc/numerics.py): a rerun may not give their numbers.")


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
    index.write_text(_html(reports, paper))
    return {"dir": report_dir, "index": index, "studies": [r.name for r in reports],
            "claims": [c for r in reports for c in r.claims], "reports": reports}


PAGE_CSS = """body{font-family:sans-serif;max-width:1100px;margin:2em auto;padding:0 1em;color:#222}
table{border-collapse:collapse;font-size:13px;margin:1em 0}td,th{border:1px solid #ccc;padding:3px 7px;text-align:right}
td:first-child,th:first-child{text-align:left}th{background:#eef}.header{background:#fff6dd;padding:.5em 1em;
font-size:13px}.holds{color:#176}.does-not-hold{color:#a22}.partly{color:#a60}.tie{color:#666}img{max-width:100%}"""


def _html(reports: Sequence[StudyReport], paper: Mapping[str, Any]) -> str:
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


__all__ = ["RENDERERS", "Claim", "StudyReport", "Table", "load_manifests", "paper_values", "spearman", "write_report"]
