"""Printed tables for evaluation summaries."""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

from rich.table import Table

from connector_bc.console import console  # re-exported: the commands read it here
from connector_bc.evaluation.runner import ENV_FAILURES, FAILURE_MODES
from connector_bc.evaluation.stats import wilson


def failure_columns(rows: list[dict[str, Any]]) -> list[str]:
    """The env's failure modes always; a run-loop stop reason (or ``other``) only where some row has
    one, so the table stays readable. Every trial still falls in exactly one column."""
    return [m for m in FAILURE_MODES if m in ENV_FAILURES or any(r["failures"].get(m, 0) for r in rows)]


def summary_table(rows: list[dict[str, Any]], title: str) -> Table:
    """One row per summary: the label columns first, then the shared result columns."""
    table = Table(title=title)
    for col in ("policy", "connector", "setup"):
        table.add_column(col)
    modes = failure_columns(rows)
    for col in ("success", "SR %", "mean steps (succ.)", *modes, "max pen. mm"):
        table.add_column(col, justify="right")
    for r in rows:
        steps = r.get("mean_steps_success")
        table.add_row(
            str(r.get("policy", "")), str(r.get("connector", "")), str(r.get("setup", "")),
            f"{r['successes']}/{r['trials']}", f"{100 * r['success_rate']:.1f}",
            "-" if steps is None else f"{steps:.1f}",
            *(str(r["failures"].get(m, 0)) for m in modes),
            f"{r.get('max_penetration_mm', float('nan')):.3f}",
        )
    return table


def print_table(rows: list[dict[str, Any]], title: str) -> None:
    console().print(summary_table(rows, title))


def print_run_table(result: dict[str, Any], title: str) -> None:
    """Per-seed rows and the paper's mu_SR / sigma_SR over seeds."""
    table = Table(title=title)
    modes = failure_columns([*result.get("per_seed", []), result] if "failures" in result else result.get("per_seed", []))
    for col in ("run", "success", "SR %", "95 % CI", "mean steps (succ.)", "t_bc / t_demo", *modes):
        table.add_column(col, justify="right" if col != "run" else "left")

    def row(name: str, r: dict[str, Any], rate: str) -> None:
        steps, ratio = r.get("mean_steps_success"), r.get("time_ratio_vs_demonstrations")
        low, high = wilson(r["successes"], r["trials"])  # pooled over the seeds on the mean's row
        table.add_row(name, f"{r['successes']}/{r['trials']}", rate, f"{100 * low:.1f}–{100 * high:.1f}",
                      "-" if steps is None else f"{steps:.1f}", "-" if ratio is None else f"{ratio:.3f}",
                      *(str(r["failures"].get(m, 0)) for m in modes))

    for r in result.get("per_seed", []):
        row(r["run"], r, f"{100 * r['success_rate']:.1f}")
    if "mu_sr" in result:
        row(f"mu ± sigma over {result['seeds']} seeds", result,
            f"{100 * result['mu_sr']:.1f} ± {100 * result['sigma_sr']:.1f}")
    console().print(table)


def write_files(out: Path, stem: str, report: dict[str, Any], text: str, draw) -> None:
    """``stem``.json (the numbers), .md (``text``) and .png (``draw(path)``) of one report in ``out``
    (``improve report``, ``finetune-rl report``)."""
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    (out / f"{stem}.json").write_text(json.dumps(report, indent=2))
    (out / f"{stem}.md").write_text(text)
    draw(out / f"{stem}.png")
