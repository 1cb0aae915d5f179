"""``connector-bc improve report``: operator corrections against the equal-effort more-demos chains.

It reads finished improve folders (one per seed, ``improve.json`` each) and, for each, its
``--baseline more-demos --match`` folder, and writes one table and one figure over the seeds:

- per round, the success on the stored test poses (μ ± σ over seeds, successes / trials pooled),
  t_bc / t_demo and the operator's steps, for the corrections and for the more-demos chains;
- round 0 and the last round on the fresh poses (``--fresh-trials``), pooled over the seeds, with
  a 95 % Wilson interval (a pooled rate over a few hundred trials is a binomial proportion);
- what an operator step is worth against a demo step: the gain in test success per 1000 steps of
  the operator's effort, for each, and their ratio.

Nothing is re-run or re-computed from episodes: every number is one the chains wrote.
"""

from __future__ import annotations

import json
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from connector_bc.evaluation.report import write_files
from connector_bc.evaluation.stats import wilson  # re-exported: the tests read it here
from connector_bc.improve.loop import aggregate_tables


@dataclass
class ImproveReportConfig:
    """Table and figure of improve chains (one per seed) beside their more-demos baselines."""

    chains: list[Path]
    """Finished improve folders, one per seed (each holds improve.json)."""
    out: Path
    """Where improve_report.md / .json / .png go."""
    baselines: list[Path] = field(default_factory=list)
    """Their `--baseline more-demos --match CHAIN` folders, in the same order (none: corrections only)."""


def load_table(folder: Path, what: str) -> dict[str, Any]:
    path = Path(folder) / "improve.json"
    if not path.is_file():
        raise FileNotFoundError(f"{path}: missing; {what} {folder} is not a finished improve chain")
    return json.loads(path.read_text())


def _check_pairs(chains: list[dict[str, Any]], baselines: list[dict[str, Any]], cfg: ImproveReportConfig) -> None:
    if baselines and len(baselines) != len(chains):
        raise ValueError(f"--baselines: {len(baselines)} folders for {len(cfg.chains)} --chains; give one per chain")
    for folder, chain, base in zip(cfg.baselines, chains, baselines, strict=False):
        if base.get("baseline") != "more-demos":
            raise ValueError(f"{folder}/improve.json: baseline = {base.get('baseline')!r}, expected 'more-demos'")
        if base["policy"] != chain["policy"]:
            raise ValueError(f"{folder}/improve.json: policy = {base['policy']!r}, but its chain's is {chain['policy']!r}")
    for folder, t in zip([*cfg.chains, *cfg.baselines], [*chains, *baselines], strict=True):
        if (t["connector"], t["realism"]) != (chains[0]["connector"], chains[0]["realism"]):
            raise ValueError(f"{folder}/improve.json: connector / realism = {t['connector']} / {t['realism']}, but "
                             f"{cfg.chains[0]} has {chains[0]['connector']} / {chains[0]['realism']}")
        if len(t["rounds"]) != len(chains[0]["rounds"]):
            raise ValueError(f"{folder}/improve.json: {len(t['rounds']) - 1} rounds, but {cfg.chains[0]} has "
                             f"{len(chains[0]['rounds']) - 1}")


def _fresh(table: dict[str, Any]) -> dict[str, Any]:
    out = {}
    for r, f in table.get("fresh", {}).items():
        low, high = wilson(f["successes"], f["trials"])
        out[r] = {**f, "wilson95": [low, high]}
    return out


def _gain_per_kstep(table: dict[str, Any]) -> float | None:
    first, last = table["rounds"][0], table["rounds"][-1]
    steps = last["operator_steps_cumulative"] / max(1, table.get("seeds", 1))  # per seed, as each chain spent
    return None if steps == 0 else 1000 * (last["success_rate"] - first["success_rate"]) / steps


def build_report(cfg: ImproveReportConfig) -> dict[str, Any]:
    chains = [load_table(p, "--chains") for p in cfg.chains]
    baselines = [load_table(p, "--baselines") for p in cfg.baselines]
    _check_pairs(chains, baselines, cfg)
    groups = {"corrections": chains, **({"more_demos": baselines} if baselines else {})}
    report: dict[str, Any] = {"connector": chains[0]["connector"], "realism": chains[0]["realism"],
                              "update": chains[0]["update"], "learn_from": chains[0]["learn_from"],
                              "seeds": len(chains), "chains": [str(p) for p in cfg.chains],
                              "baselines": [str(p) for p in cfg.baselines], "per_seed": {}}
    for name, tables in groups.items():
        agg = aggregate_tables(tables)
        report[name] = {"rounds": agg["rounds"], "fresh": _fresh(agg), "gain_per_1000_steps": _gain_per_kstep(agg)}
        report["per_seed"][name] = [[r["success_rate"] for r in t["rounds"]] for t in tables]
    if baselines:
        mine, theirs = report["corrections"]["gain_per_1000_steps"], report["more_demos"]["gain_per_1000_steps"]
        report["step_worth_ratio"] = None if not mine or not theirs or theirs <= 0 else mine / theirs
    return report


def _sr(row: dict[str, Any], seeds: int) -> str:
    spread = f" ± {100 * row.get('sigma_sr', 0.0):.1f}" if seeds > 1 else ""
    return f"{100 * row['success_rate']:.1f}{spread} ({row['successes']}/{row['trials']})"


def _ratio(value: float | None) -> str:
    return "–" if value is None else f"{value:.3f}"


def markdown(report: dict[str, Any]) -> str:
    seeds, groups = report["seeds"], [g for g in ("corrections", "more_demos") if g in report]
    lines = [f"# improve report: {report['connector']}, realism {report['realism']}, update {report['update']}, "
             f"learn from {report['learn_from']}, {seeds} seed(s)", "",
             "Success on the stored test poses per round (μ ± σ over seeds; successes / trials pooled). Operator steps:",
             "the steps the operator drove in that round, summed over the seeds (cumulative in brackets); for the",
             "more-demos chains, the steps of their plain demos.", ""]
    cols = ["round"]
    for g in groups:
        label = "corrections" if g == "corrections" else "more demos"
        cols += [f"{label}: SR %", f"{label}: t_bc / t_demo", f"{label}: operator steps (cum.)"]
    lines += ["| " + " | ".join(cols) + " |", "|" + "---|" * len(cols)]
    for i, _ in enumerate(report["corrections"]["rounds"]):
        cells = [str(i)]
        for g in groups:
            row = report[g]["rounds"][i]
            cells += [_sr(row, seeds), _ratio(row["time_ratio_vs_demonstrations"]),
                      f"{row['operator_steps']} ({row['operator_steps_cumulative']})"]
        lines.append("| " + " | ".join(cells) + " |")
    fresh_rows = [(g, r, f) for g in groups for r, f in report[g]["fresh"].items()]
    if fresh_rows:
        lines += ["", "Fresh poses (never a test or rollout pose; the same poses for a chain and its baseline), pooled:", "",
                  "| chains | round | success | SR % | 95 % Wilson | t_bc / t_demo |", "|---|---|---|---|---|---|"]
        for g, r, f in fresh_rows:
            low, high = f["wilson95"]
            lines.append(f"| {g.replace('_', ' ')} | {r} | {f['successes']}/{f['trials']} | {100 * f['success_rate']:.1f} | "
                         f"{100 * low:.1f}–{100 * high:.1f} | {_ratio(f['time_ratio_vs_demonstrations'])} |")
    lines += ["", "Per seed, SR % by round:", ""]
    for g in groups:
        for s, rates in enumerate(report["per_seed"][g]):
            lines.append(f"- {g.replace('_', ' ')}, {Path(report['chains' if g == 'corrections' else 'baselines'][s])}: "
                         + " → ".join(f"{100 * v:.1f}" for v in rates))
    lines.append("")
    for g in groups:
        gain = report[g]["gain_per_1000_steps"]
        lines.append(f"- {g.replace('_', ' ')}: {'–' if gain is None else f'{100 * gain:+.2f}'} points of test success per "
                     "1000 steps of the operator (last round against round 0, per seed)")
    if report.get("step_worth_ratio") is not None:
        lines.append(f"- an operator correction step is worth **{report['step_worth_ratio']:.2f}×** a demo step, by that measure")
    elif "more_demos" in report:
        lines.append("- the more-demos chains did not gain, so no ratio of worth is defined")
    return "\n".join(lines) + "\n"


def plot(report: dict[str, Any], path: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(5.2, 3.4))
    styles = {"corrections": ("tab:blue", "o", "corrections (HG-DAgger)"), "more_demos": ("tab:gray", "s", "more demos")}
    for g, (color, marker, label) in styles.items():
        if g not in report:
            continue
        rows = report[g]["rounds"]
        x = [r["operator_steps_cumulative"] / report["seeds"] for r in rows]
        y = [100 * r["success_rate"] for r in rows]
        err = [100 * r.get("sigma_sr", 0.0) for r in rows]
        ax.errorbar(x, y, yerr=err, marker=marker, color=color, capsize=3, label=label)
        final = report[g]["fresh"].get(str(len(rows) - 1))
        if final:
            low, high = final["wilson95"]
            ax.errorbar([x[-1]], [100 * final["success_rate"]], yerr=[[100 * (final["success_rate"] - low)],
                        [100 * (high - final["success_rate"])]], marker="*", markersize=11, color=color, ls="none",
                        label=f"{label}: {final['trials']} fresh poses")
    ax.set_xlabel("operator steps per seed, cumulative")
    ax.set_ylabel("test success %")
    ax.set_ylim(-2, 102)
    ax.legend(fontsize=7, loc="lower right")
    ax.set_title(f"{report['connector']}, {report['realism']}, {report['seeds']} seed(s)", fontsize=9)
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)


def write_report(cfg: ImproveReportConfig) -> dict[str, Any]:
    report = build_report(cfg)
    write_files(cfg.out, "improve_report", report, markdown(report), lambda path: plot(report, path))
    return report


__all__ = ["ImproveReportConfig", "build_report", "markdown", "wilson", "write_report"]
