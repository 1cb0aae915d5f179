"""The pieces every study page is built of (issue 40): the table (:class:`Column`, :class:`Table`),
the paper's claims (:class:`Claim`), one study's page (:class:`StudyReport`), the cell formats, the
figure helper and the paper's colours, the paired test of two rows and the x-y table of the realism
and calibration studies.

Every study page (``components_report.py``, ``history_report.py``, ``demos_report.py``,
``connectors_report.py``, ``mse_report.py``, ``policies_report.py``, ``realism_report.py``,
``budget_report.py``), the HTML index (``report_index.py``) and the writer (``report.py``) import
them from here, so that no page imports another to reach them.
"""

from __future__ import annotations

import csv
import html
import math
import tomllib
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field
from importlib import resources
from pathlib import Path
from typing import Any

import numpy as np

from connector_bc.experiments.studies import group_results, pooled_interval, summarize

BLUE = (0 / 255, 91 / 255, 127 / 255)  # the paper's steelblue31119180
GREEN = (23 / 255, 156 / 255, 125 / 255)  # the paper's fraunhofergreen
CONTROL_HZ = 20


def paper_values() -> dict[str, Any]:
    """The paper's numbers (paper_values.toml), by table / figure."""
    text = resources.files("connector_bc.experiments").joinpath("paper_values.toml").read_text()
    return tomllib.loads(text)


# --- tables ----------------------------------------------------------------------------------------


def _num(digits: int) -> Callable[[Any], str]:
    return lambda v: "—" if v is None or (isinstance(v, float) and math.isnan(v)) else f"{v:.{digits}f}"


def _interval(v: Any) -> str:
    return "—" if v is None else f"{v[0]:.1f}–{v[1]:.1f}"


def _int(v: Any) -> str:
    return "—" if v is None else f"{int(v):,}"


def _text(v: Any) -> str:
    return "—" if v is None else str(v)


@dataclass
class Column:
    key: str
    header: str
    fmt: Callable[[Any], str] = _text


@dataclass
class Table:
    columns: list[Column]
    rows: list[dict[str, Any]] = field(default_factory=list)

    def markdown(self) -> str:
        lines = ["| " + " | ".join(c.header for c in self.columns) + " |",
                 "|" + "|".join("---" for _ in self.columns) + "|"]
        lines += ["| " + " | ".join(c.fmt(r.get(c.key)) for c in self.columns) + " |" for r in self.rows]
        return "\n".join(lines)

    def html(self) -> str:
        head = "".join(f"<th>{html.escape(c.header)}</th>" for c in self.columns)
        body = "".join("<tr>" + "".join(f"<td>{html.escape(c.fmt(r.get(c.key)))}</td>" for c in self.columns)
                       + "</tr>" for r in self.rows)
        return f"<table><thead><tr>{head}</tr></thead><tbody>{body}</tbody></table>"

    def write_csv(self, path: Path) -> None:
        with open(path, "w", newline="") as handle:
            writer = csv.DictWriter(handle, fieldnames=[c.key for c in self.columns], extrasaction="ignore")
            writer.writeheader()
            writer.writerows(self.rows)


@dataclass
class Claim:
    id: str
    source: str
    paper: str
    verdict: str
    """holds | does not hold | partly | tie | not enough cells"""
    detail: str

    def line(self) -> str:
        return f"**{self.verdict}** — {self.paper} ({self.source}) Twin: {self.detail}"


@dataclass
class StudyReport:
    name: str
    title: str
    manifest: dict[str, Any]
    table: Table
    figure: Path | None = None
    notes: list[str] = field(default_factory=list)
    claims: list[Claim] = field(default_factory=list)
    demonstrator_note: str = ""
    """Which non-default demonstrator made the cells and which were rendered with a stale image format, or '' (:func:`demonstrator_note`, :func:`images_note`)."""
    coverage_note: str = ""
    """Which of the scale's rows have no finished cell, or '': the whole-paper page repeats it, since
    its merged table shows only rows that ran."""


def _claim(paper: Mapping[str, Any], cid: str, verdict: str, detail: str) -> Claim:
    source, words = paper["claims"][cid]
    return Claim(cid, source, words, verdict, detail)


def _seeds(s: Mapping[str, Any], expected: int) -> str:
    return f"{s.get('n', 0)}/{expected}"


def _complete(points: Mapping[Any, Mapping[str, Any]]) -> dict[Any, Mapping[str, Any]]:
    """The points (rows, x values) with at least one finished cell: the ones a claim can judge."""
    return {x: s for x, s in points.items() if s.get("n")}


def spearman(x: Sequence[float], y: Sequence[float]) -> float:
    """Spearman's rank correlation (average ranks for ties); nan below 3 points or for a constant."""
    def ranks(v: Sequence[float]) -> np.ndarray:
        v = np.asarray(v, float)
        order = v.argsort(kind="stable")
        r = np.empty(len(v))
        r[order] = np.arange(len(v))
        for value in np.unique(v):  # average ties
            r[v == value] = r[v == value].mean()
        return r

    if len(x) < 3:
        return float("nan")
    rx, ry = ranks(x), ranks(y)
    if rx.std() == 0 or ry.std() == 0:
        return float("nan")
    return float(np.corrcoef(rx, ry)[0, 1])


def _expected_seeds(manifest: Mapping[str, Any]) -> int:
    return len(manifest["scale"]["seeds"])


# --- figures ----------------------------------------------------------------------------------------


def _figure(path_stem: Path, draw: Callable[[Any], None], size: tuple[float, float], panels: int = 0) -> Path:
    """``draw(ax)``; with ``panels`` > 0, ``draw(axes)`` on that many side-by-side panels sharing y."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(1, max(panels, 1), figsize=size, sharey=True, squeeze=False)
    axes = list(ax[0])
    draw(axes if panels else axes[0])
    for a in axes:
        a.grid(True, color=(176 / 255,) * 3, linewidth=0.5)
    fig.tight_layout()
    png = path_stem.with_suffix(".png")
    fig.savefig(png, dpi=150)
    fig.savefig(path_stem.with_suffix(".pdf"))
    plt.close(fig)
    return png


# --- paired tests ----------------------------------------------------------------------------------


def paired_outcomes(results: Sequence[Mapping[str, Any]]) -> tuple[list[bool], list[tuple]]:
    """Successes and start poses of the seeds' episodes, in seed order (for a paired test)."""
    episodes = [e for r in sorted(results, key=lambda r: r["seed"]) for e in r["eval"]["episodes"]]
    return [bool(e["success"]) for e in episodes], [tuple(sorted(e["start_pose"].items())) for e in episodes]


def paired_test(a: Sequence[Mapping[str, Any]], b: Sequence[Mapping[str, Any]]):
    """McNemar's exact test of two rows on their common seeds (evaluation/stats.py), or None where
    they share no seed or their poses differ."""
    from connector_bc.evaluation.stats import mcnemar

    seeds = sorted({r["seed"] for r in a} & {r["seed"] for r in b})
    if not seeds:
        return None
    (wins_a, poses_a), (wins_b, poses_b) = (paired_outcomes([r for r in rs if r["seed"] in seeds]) for rs in (a, b))
    return mcnemar(wins_a, wins_b) if poses_a == poses_b else None


def pooled_rate(results: Sequence[Mapping[str, Any]]) -> dict[str, Any]:
    """The seeds' pooled success rate (percent) with its 95 % Wilson interval."""
    successes = sum(r["eval"]["successes"] for r in results)
    trials = sum(r["eval"]["trials"] for r in results)
    low, high = pooled_interval(results)
    return {"sr": 100.0 * successes / trials if trials else None, "lo": low, "hi": high,
            "successes": successes, "trials": trials}


def fmt_rate(rate: Mapping[str, Any] | None) -> str:
    if not rate or rate.get("sr") is None:
        return "—"
    return f"{rate['sr']:.1f} [{rate['lo']:.1f}, {rate['hi']:.1f}]"


def fmt_test(test) -> str:
    """A paired test's difference in points and its p, or '—' where the pair did not run."""
    return "—" if test is None else f"{test.delta_points:+.1f} (p {test.p_value:.2g})"


def failure_counts(results: Sequence[Mapping[str, Any]]) -> str:
    """The failures of the pooled trials, most frequent first."""
    counts: dict[str, int] = {}
    for r in results:
        for name, n in r["eval"]["failures"].items():
            counts[name] = counts.get(name, 0) + n
    return ", ".join(f"{n} {name}" for name, n in sorted(counts.items(), key=lambda kv: -kv[1]) if n) or "none"


def paired_note(manifest: Mapping[str, Any], results: Mapping[str, Any], by: str = "row") -> str:
    """The best two rows by pooled success, compared pose by pose (issue 39's paired verdict)."""
    groups = {name: rs for (name,), rs in group_results(manifest["entries"], results, (by,)).items() if rs}
    if len(groups) < 2:
        return ""
    rate = lambda rs: sum(r["eval"]["successes"] for r in rs) / max(1, sum(r["eval"]["trials"] for r in rs))  # noqa: E731
    first, second = sorted(groups, key=lambda n: -rate(groups[n]))[:2]
    test = paired_test(groups[first], groups[second])
    if test is None:
        return f"Paired verdict: {first} and {second} ran on different poses; no paired test."
    fresh = all(r["config"].get("eval_poses") == "fresh" for r in groups[first] + groups[second])
    poses = "fresh poses per seed" if fresh else "the stored poses, one set repeated for every seed"
    return f"Paired verdict, the best two rows on {poses}: {test.verdict(str(first), str(second))}."


# --- x-y tables (realism, calibration) ------------------------------------------------------------


def _paper_point(paper, curve: str, x: int) -> float | None:
    """Fig. 3's k sweep (h = 1) or Fig. 4's median over seeds at ``x``; None where the paper has none."""
    if curve == "history":
        f = paper["figure_3"]["history"]
        return dict(zip(f["k"], f["mu_sr"])).get(x)
    f = paper["figure_4"]
    return dict(zip(f["m_text"], f["median"])).get(x)


def _xy_report(manifest, results, paper, out: Path, by: str, title: str) -> StudyReport:
    """One row per ``by`` value (a profile, or a curve), one column per x (k or m): μ_SR ± σ_SR."""
    expected = _expected_seeds(manifest)
    groups = group_results(manifest["entries"], results, (by, "x"))
    labels = list(dict.fromkeys(e["role"][by] for e in manifest["entries"]))
    xs = sorted({x for _, x in groups})
    columns = [Column("row", by)] + [Column(f"x{x}", f"{'k' if by == 'row' else 'x'} = {x}") for x in xs]
    rows = []
    for label in labels:
        row: dict[str, Any] = {"row": label}
        for x in xs:
            cells = groups.get((label, x))
            if cells:
                s = summarize(cells)
                row[f"x{x}"] = f"{s['mu_sr']:.1f} ± {s['sigma_sr']:.1f} ({_seeds(s, expected)})"
            elif (label, x) in groups:
                row[f"x{x}"] = f"— (0/{expected})"
        rows.append(row)
    if by == "curve":
        for curve in labels:
            rows.append({"row": f"paper: {curve}", **{f"x{x}": _num(1)(_paper_point(paper, curve, x)) for x in xs}})
    notes = ["μ_SR ± σ_SR % over seeds (seeds done / expected in brackets); J test poses per seed as in the header."]
    return StudyReport(manifest["study"], title, dict(manifest), Table(columns, rows), notes=notes)


# --- notes -----------------------------------------------------------------------------------------


def _realism_note(manifest) -> str:
    realism = manifest.get("derived", {}).get("realism") or manifest["scale"].get("realism")
    return f"Realism profile of every cell: {realism} (the study's default is hardware; issue 18)."
