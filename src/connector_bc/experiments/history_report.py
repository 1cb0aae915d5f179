"""The page of Fig. 3 (``history-horizon``): μ_SR over the history length k at h = 1, then over
the prediction horizon h at the best k, beside the paper's curves, with its two claims: history
helps, the horizon hardly matters.
"""

from __future__ import annotations

from pathlib import Path

from connector_bc.experiments.report_tables import (BLUE, GREEN, Claim, Column, StudyReport, Table, _claim, _complete,
                                                    _expected_seeds, _figure, _num, _seeds, spearman)
from connector_bc.experiments.studies import group_results, summarize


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
