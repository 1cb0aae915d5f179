"""The ``mse-vs-success`` page: one point per trained config of a folder (its lowest validation
MSE against its success), with the paper's claim that a low MSE does not mean a high success. It
needs no run of its own: ``report.write_report`` adds it wherever a folder has studies.
"""

from __future__ import annotations

from collections.abc import Mapping
from pathlib import Path
from typing import Any

from connector_bc.experiments.cells import stable_hash
from connector_bc.experiments.report_tables import (BLUE, GREEN, Claim, Column, StudyReport, Table, _claim, _figure,
                                                    _num, spearman)
from connector_bc.experiments.studies import summarize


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
