"""Table IV before and after the demonstrator fix, from the committed cells, beside the paper.

    .venv/bin/python scripts/table4_report.py docs/results/studies/cpu > docs/results/table4/table4.md

Rows per (demonstrator, image format): human-like-1, -2 or -3, and images v1 (the grey-level
bug), v2 (fixed) or v3 (the ideal camera anti-aliased; sim/webcam.IMAGE_FORMAT). Only `ideal` cells. Rows: A-D in the positioning setup and
the car door in its own setup, cpu scale, 108 demos, k = h = 10.
"""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np

from connector_bc.experiments.cells import cell_demonstrator, cell_images, load_results
from connector_bc.experiments.report_tables import paper_values

ROWS = ("A", "B", "C", "D", "car_door")


def _is_table4_cell(r: dict) -> bool:
    c, d = r["config"], r["config"]["data"]
    want_setup = "car_door" if d["connector"] == "car_door" else "positioning"
    return (r["kind"] == "bc" and d["setup"] == want_setup and d["grid"] == "3,6,6" and c["history"] == 10
            and c["horizon"] == 10 and c["sensor"] == "feedforward" and c["head"] == "feedforward"
            and c.get("readout") == "spatial_softmax" and not c.get("max_demos") and d["image_size"] == 96)


def _row(cells: list[dict]) -> dict:
    cells = sorted(cells, key=lambda r: r["seed"])  # "per seed" reads in seed order, as "seeds" does
    rates = np.array([100 * r["eval"]["success_rate"] for r in cells])
    steps = [e["steps"] for r in cells for e in r["eval"]["episodes"] if e["success"]]
    demo = float(np.mean([r["eval"]["mean_steps_demonstrations"] for r in cells]))
    fails: dict[str, int] = {}
    for r in cells:
        for k, v in r["eval"]["failures"].items():
            if v:
                fails[k] = fails.get(k, 0) + v
    return {"seeds": [r["seed"] for r in cells], "mu": rates.mean(), "sigma": rates.std(ddof=1) if len(rates) > 1 else 0.0,
            "per_seed": rates.tolist(), "bc": float(np.mean(steps)) if steps else None, "demo": demo,
            "successes": sum(r["eval"]["successes"] for r in cells), "trials": sum(r["eval"]["trials"] for r in cells),
            "failures": fails}


def main(out: str) -> int:
    results = [r for r in load_results(Path(out)).values() if _is_table4_cell(r)]
    paper = paper_values()["table_4"]["rows"]
    print("| connector | demonstrator | seeds | μ_SR % | σ_SR | per seed % | trials | failures | t_demo steps | t_bc steps "
          "| t_bc / t_demo | paper μ_SR ± σ_SR | paper t_human | paper t_bc / t_human |")
    print("|---|---|---|---|---|---|---|---|---|---|---|---|---|---|")
    means: dict[str, list[float]] = {}
    versions = {("human-like-1", 1): "human-like-1, images v1 (grey bug)",
                ("human-like-2", 1): "human-like-2, images v1 (grey bug)",
                ("human-like-1", 2): "human-like-1, images v2 (grey fix)",
                ("human-like-2", 2): "human-like-2, images v2 (grey fix)",
                ("human-like-1", 3): "human-like-1, images v3 (anti-aliased)",
                ("human-like-3", 3): "human-like-3, images v3 (anti-aliased)"}
    for (demonstrator, images), version in versions.items():
        for name in ROWS:
            cells = [r for r in results if r["config"]["data"]["connector"] == name
                     and cell_demonstrator(r) == demonstrator and cell_images(r) == images
                     and r["config"]["data"].get("realism", "ideal") == "ideal"]
            if not cells:
                continue
            s = _row(cells)
            p = paper.get(name)
            ratio = s["bc"] / s["demo"] if s["bc"] else None
            if name != "car_door":
                means.setdefault(version, []).append(s["mu"])
            fails = ", ".join(f"{v} {k}" for k, v in sorted(s["failures"].items())) or "—"
            bc = "—" if s["bc"] is None else f"{s['bc']:.1f}"
            paper_cells = (f"{p['mu_sr']:.1f} ± {p['sigma_sr']:.2f} | {p['t_human_steps']} | "
                           f"{p['t_bc_steps'] / p['t_human_steps']:.2f}") if p else "93.3 ± 5.8 (§IV, 108 demos) | ≈ 120 | 1.10"
            print(f"| {name} | {version} | {','.join(map(str, s['seeds']))} | {s['mu']:.1f} | {s['sigma']:.1f} | "
                  f"{' / '.join(f'{v:.1f}' for v in s['per_seed'])} | {s['successes']}/{s['trials']} | {fails} | "
                  f"{s['demo']:.1f} | {bc} | "
                  f"{'—' if ratio is None else f'{ratio:.2f}'} | {paper_cells} |")
    print()
    for version, mus in means.items():
        print(f"- mean μ_SR over A-D with {version}: {np.mean(mus):.1f} % over {len(mus)} connectors (paper 92.8 %)")
    return 0


if __name__ == "__main__":
    raise SystemExit(main(sys.argv[1] if len(sys.argv) > 1 else "docs/results/studies/cpu"))
