"""The pages of issue 18: ``policies`` (the paper's network against ACT and Diffusion Policy, one
row per connector, policy and m, with the demos curves of the best rows) and ``execution`` (one
network's chunk executed four ways from the same trained models). Both share one table builder.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np

from connector_bc.experiments.report_tables import (BLUE, GREEN, Column, StudyReport, Table, _expected_seeds, _figure,
                                                    _int, _num, _realism_note, _seeds)
from connector_bc.experiments.studies import group_results, summarize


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
