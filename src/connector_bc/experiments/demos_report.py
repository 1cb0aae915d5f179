"""The page of Fig. 4 (``demos``): the spread of the seeds' success over the number of
demonstrations m beside the stride-search baseline, with its two claims: more demos help, and
enough of them beat the stride search.
"""

from __future__ import annotations

import math
from pathlib import Path

from connector_bc.experiments.report_tables import (BLUE, GREEN, Claim, Column, StudyReport, Table, _claim, _complete,
                                                    _expected_seeds, _figure, _num, _seeds, spearman)
from connector_bc.experiments.studies import group_results, summarize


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
