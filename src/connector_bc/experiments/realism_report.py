"""The realism study's report (issue 14): which factor of ``hardware`` costs the most success, and
which makes history matter, read off the rows of ``study realism``.

Each row is a profile: ``ideal``, ``hardware``, ``hardware - F`` (one factor switched off) and
``ideal + F`` (one switched on), each at k = 1 and k = 10 (h = 1, 108 car-door demos). Two
differences answer the two questions, both in points of μ_SR:

- a factor's **cost** at k = 10: ``hardware - F`` minus ``hardware`` (what switching it off gives
  back), and ``ideal`` minus ``ideal + F`` (what switching it on takes);
- a row's **history gain**: its k = 10 minus its k = 1. The paper's Fig. 3 is a gain of 66.7.

The study runs 108 demos only, so it cannot say which factor makes demos matter; the report says
so rather than guess (Fig. 4 under a profile is ``study demos``). Rows with fewer seeds than the
scale asks for are marked, and a finding over such rows says how many seeds it rests on.
"""

from __future__ import annotations

from collections.abc import Mapping
from pathlib import Path
from typing import Any

from connector_bc.experiments.report_tables import BLUE, GREEN, Column, StudyReport, _expected_seeds, _figure, _xy_report
from connector_bc.experiments.studies import group_results, summarize

PAPER_K = {1: 30.0, 10: 96.7}
"""Fig. 3 of the paper at h = 1, %."""


def _points(value: float | None) -> str:
    return "—" if value is None else f"{value:+.1f}"


def _factor_of(row: str) -> tuple[str, str] | None:
    """('hardware' | 'ideal', factor) of an ablation row, None for a base row."""
    for base, sign in (("hardware", " - "), ("ideal", " + ")):
        if row.startswith(base + sign):
            return base, row.removeprefix(base + sign)
    return None


def realism_summary(manifest: Mapping[str, Any], results: Mapping[str, Any]) -> dict[str, dict[str, Any]]:
    """row -> {"k1", "k10": summaries (None if no cell), "gain", "cost": points or None, "seeds": the
    fewer seeds of its two k, "seeds_k10": those of k = 10, which the cost rests on}."""
    groups = group_results(manifest["entries"], results, ("row", "x"))
    rows = list(dict.fromkeys(e["role"]["row"] for e in manifest["entries"]))
    out: dict[str, dict[str, Any]] = {}
    for row in rows:
        s = {k: summarize(groups[(row, k)]) if groups.get((row, k)) else None for k in (1, 10)}
        gain = s[10]["mu_sr"] - s[1]["mu_sr"] if s[1] and s[10] else None
        out[row] = {"k1": s[1], "k10": s[10], "gain": gain,
                    "seeds": min((v["n"] if v else 0) for v in s.values()), "seeds_k10": s[10]["n"] if s[10] else 0}
    for row, r in out.items():
        parsed = _factor_of(row)
        r["cost"] = None
        if parsed and r["k10"] and out.get(parsed[0], {}).get("k10"):
            base = out[parsed[0]]["k10"]["mu_sr"]
            r["cost"] = r["k10"]["mu_sr"] - base if parsed[0] == "hardware" else base - r["k10"]["mu_sr"]
    return out


def _findings(summary: Mapping[str, Mapping[str, Any]], expected: int) -> list[str]:
    def seeds(row: str, field: str = "seeds") -> str:
        n = summary[row][field]
        return "" if n >= expected else f" ({n} of {expected} seeds)"

    notes = []
    costs = [(r["cost"], row) for row, r in summary.items() if r["cost"] is not None]
    for base, verb in (("hardware", "switching it off gives back"), ("ideal", "switching it on takes")):
        ranked = sorted(((c, row) for c, row in costs if row.startswith(base)), reverse=True)
        if ranked:
            cost, row = ranked[0]
            others = ", ".join(f"{_factor_of(r)[1]} {c:+.1f}" for c, r in ranked[1:])
            notes.append(f"From {base}: the factor that costs the most success at k = 10 is **{_factor_of(row)[1]}**: "
                         f"{verb} {cost:+.1f} points{seeds(row, 'seeds_k10')}" + (f"; the others: {others}." if others else "."))
    for base in ("hardware", "ideal"):
        if summary.get(base, {}).get("gain") is None:
            continue
        effects = []  # how much a factor adds to the history gain: with it minus without it
        for row, r in summary.items():
            parsed = _factor_of(row)
            if parsed and parsed[0] == base and r["gain"] is not None:
                with_it, without = (summary[base]["gain"], r["gain"]) if base == "hardware" else (r["gain"], summary[base]["gain"])
                effects.append((with_it - without, parsed[1], row))
        if effects:
            effects.sort(reverse=True)
            effect, factor, row = effects[0]
            others = ", ".join(f"{f} {e:+.1f}" for e, f, _ in effects[1:])
            notes.append(f"From {base} (history gain {summary[base]['gain']:+.1f}; the paper's Fig. 3: "
                         f"{PAPER_K[10] - PAPER_K[1]:+.1f}): the factor that adds the most to the history gain is "
                         f"**{factor}**, {effect:+.1f} points{seeds(row)}" + (f"; the others: {others}." if others else ".")
                         + ("" if effect > 0 else " No factor makes history matter more."))
    notes.append("Which factor makes demos matter is not measured here: every row has 108 demos. The demos curve "
                 "of a profile is `study demos --realism P`.")
    return notes


def report_realism(manifest, results, paper, out: Path) -> StudyReport:
    rep = _xy_report(manifest, results, paper, out, "row", manifest.get("title", "realism"))
    expected = _expected_seeds(manifest)
    summary = realism_summary(manifest, results)
    for row in rep.table.rows:
        r = summary.get(row["row"], {})
        row["gain"], row["cost"] = r.get("gain"), r.get("cost")
    rep.table.columns += [Column("gain", "history gain (k = 10 − k = 1)", _points),
                          Column("cost", "factor's cost at k = 10", _points)]
    rep.notes += [f"Paper (Fig. 3, h = 1): k = 1 {PAPER_K[1]} %, k = 10 {PAPER_K[10]} %.",
                  "A factor's cost is `hardware - F` minus `hardware`, or `ideal` minus `ideal + F`, at k = 10: "
                  "positive when the factor costs success.", *_findings(summary, expected)]
    drawn = [(row, r) for row, r in summary.items() if r["k1"] or r["k10"]]
    if drawn:
        def draw(ax) -> None:
            ys = range(len(drawn))
            for offset, k, color in ((-0.2, 1, GREEN), (0.2, 10, BLUE)):
                mus = [r[f"k{k}"]["mu_sr"] if r[f"k{k}"] else 0.0 for _, r in drawn]
                sds = [r[f"k{k}"]["sigma_sr"] if r[f"k{k}"] else 0.0 for _, r in drawn]
                ax.barh([y + offset for y in ys], mus, height=0.38, xerr=sds, color=color, label=f"k = {k}",
                        capsize=2)
                ax.axvline(PAPER_K[k], color=color, linestyle="--", linewidth=1, label=f"paper, k = {k}")
            def label(row: str, r: Mapping[str, Any]) -> str:
                if r["seeds"] >= expected:
                    return row
                n = [r[f"k{k}"]["n"] if r[f"k{k}"] else 0 for k in (1, 10)]
                return f"{row} (seeds: k = 1 {n[0]}/{expected}, k = 10 {n[1]}/{expected})"

            ax.set_yticks(list(ys), [label(row, r) for row, r in drawn])
            ax.invert_yaxis()
            ax.set_xlim(0, 100)
            ax.set_xlabel("success rate % (μ ± σ over seeds)")
            ax.legend(loc="lower right", fontsize=7)

        rep.figure = _figure(out / "realism", draw, (7.0, 0.45 * len(drawn) + 1.6))
    return rep


__all__ = ["PAPER_K", "realism_summary", "report_realism"]
