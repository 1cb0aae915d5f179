"""``connector-bc finetune-rl report``: BC against BC + residual over seeds, with the learning curves.

It reads two kinds of files that the runs wrote, and re-runs nothing:

- ``--evals``: ``evaluate --json`` results of BC alone (``--residual none``) and of BC + residual,
  on the stored test poses and on fresh poses. They are grouped by connector, by policy (with or
  without a residual) and by pose set. The stored poses give μ ± σ over the seeds, as the study
  tables do; the fresh poses are pooled into one binomial rate with a 95 % Wilson interval;
- ``--residuals``: the residual folders (or copies of their ``train/`` files), for the env steps,
  the training time and ``episodes.jsonl``, the learning curve: training success (the stochastic
  policy, a window of episodes) against env steps, one line per seed and their mean per connector.

The training episodes of the curve's last half are fitted by a line. Where it rises by more than
twice its standard error, the report says how many env steps the line would need to reach
``--aim`` and how long that is at the measured speed; where it does not, it says that no
extrapolation can be drawn.
"""

from __future__ import annotations

import json
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from connector_bc.evaluation.report import write_files
from connector_bc.evaluation.stats import wilson
from connector_bc.finetune.train import read_episodes, windowed_success

STORED = "dataset test poses"


@dataclass
class FinetuneReportConfig:
    """Table and figure of BC against BC + residual (docs/finetune.md)."""

    evals: list[Path]
    """`evaluate --json` files of BC (--residual none) and BC + residual, stored and fresh poses."""
    out: Path
    """Where finetune_report.md / .json / .png go."""
    residuals: list[Path] = field(default_factory=list)
    """The residual folders (their train/ holds summary.json and episodes.jsonl), for compute and curves."""
    window: int = 50
    """Episodes per point of the learning curve."""
    aim: float = 0.995
    """The success the extrapolation is drawn to (issue 17: 99.5 %)."""


def _read(path: Path, what: str) -> Any:
    if not Path(path).is_file():
        raise FileNotFoundError(f"{path}: missing; {what}")
    return json.loads(Path(path).read_text())


def _eval_key(path: Path, result: dict[str, Any]) -> tuple[str, str, str]:
    for name in ("connector", "poses", "residuals", "per_seed"):
        if name not in result:
            raise ValueError(f"{path}: field {name!r} is missing; not an `evaluate --json` result")
    if len(result["residuals"]) != 1:
        raise ValueError(f"{path}: residuals = {result['residuals']}, expected one policy per file")
    policy = "BC" if result["residuals"][0] is None else "BC + residual"
    poses = "stored" if result["poses"] == STORED else "fresh"
    return result["connector"], policy, poses


def group_evals(paths: list[Path]) -> dict[tuple[str, str, str], list[dict[str, Any]]]:
    groups: dict[tuple[str, str, str], list[dict[str, Any]]] = {}
    for path in paths:
        result = _read(path, "--evals names an evaluate --json result that does not exist")
        groups.setdefault(_eval_key(path, result), []).append({**result, "file": str(path)})
    return groups


def summarise(results: list[dict[str, Any]], poses: str) -> dict[str, Any]:
    rates = np.array([r["success_rate"] for r in results])
    successes, trials = sum(r["successes"] for r in results), sum(r["trials"] for r in results)
    ratios = [r["time_ratio_vs_demonstrations"] for r in results if r["time_ratio_vs_demonstrations"] is not None]
    low, high = wilson(successes, trials)
    return {"poses": poses, "seeds": len(results), "mu_sr": float(rates.mean()),
            "sigma_sr": float(rates.std(ddof=1)) if len(rates) > 1 else 0.0, "successes": successes,
            "trials": trials, "pooled_sr": successes / trials, "wilson95": [low, high],
            "time_ratio_vs_demonstrations": float(np.mean(ratios)) if ratios else None,
            "per_seed": [r["success_rate"] for r in results], "files": [r["file"] for r in results]}


def _train_files(folder: Path) -> Path:
    """A residual folder keeps them in train/; a copy in docs/results keeps them flat."""
    return folder / "train" if (folder / "train" / "summary.json").is_file() else folder


def load_residual(folder: Path) -> dict[str, Any]:
    files = _train_files(Path(folder))
    summary = _read(files / "summary.json", f"--residuals {folder} is not a finished finetune-rl residual")
    settings = _read(files / "finetune_config.json", f"--residuals {folder} has no settings")
    episodes = read_episodes(files)
    return {"folder": str(folder), "connector": settings["twin"]["connector"], "seed": int(settings["finetune"]["seed"]),
            "env_steps": summary["env_steps"], "seconds": summary["seconds"],
            "steps": [e["env_steps"] for e in episodes], "success": [bool(e["success"]) for e in episodes]}


def extrapolate(residuals: list[dict[str, Any]], aim: float) -> dict[str, Any]:
    """A least-squares line through every training episode's outcome (0 or 1) in the last half of the
    shortest run, all seeds pooled; it counts as rising only where its slope passes twice its
    standard error (the outcomes are independent Bernoulli draws; the windowed curve's points are not)."""
    end = min(r["env_steps"] for r in residuals)
    last_half = [(s, ok) for r in residuals for s, ok in zip(r["steps"], r["success"], strict=True) if end / 2 <= s <= end]
    x, y = (np.array(v, dtype=float) for v in zip(*last_half)) if last_half else (np.array([]), np.array([]))
    none = {"slope_per_100k": None, "slope_se_per_100k": None, "rises": False, "steps_to_aim": None, "hours_to_aim": None}
    if len(x) < 3 or np.ptp(x) == 0:
        return none
    slope, intercept = np.polyfit(x, y, 1)
    residual = y - (intercept + slope * x)
    se = float(np.sqrt(residual.var(ddof=2) / np.sum((x - x.mean()) ** 2)))
    speed = sum(r["env_steps"] for r in residuals) / sum(r["seconds"] for r in residuals)
    out = {**none, "from_steps": float(end / 2), "to_steps": float(end), "episodes": int(len(x)),
           "slope_per_100k": float(slope * 1e5), "slope_se_per_100k": se * 1e5, "at_end": float(intercept + slope * end),
           "env_steps_per_s": speed, "rises": bool(slope > 2 * se)}
    if out["rises"]:
        steps = (aim - intercept) / slope
        out["steps_to_aim"] = float(steps)
        out["hours_to_aim"] = float(steps / speed / 3600)
    return out


def build_report(cfg: FinetuneReportConfig, residuals: list[dict[str, Any]] | None = None) -> dict[str, Any]:
    """``residuals``: ``cfg.residuals`` already loaded (load_residual), or None to load them here."""
    groups = group_evals(cfg.evals)
    residuals = [load_residual(p) for p in cfg.residuals] if residuals is None else residuals
    connectors = sorted({k[0] for k in groups} | {r["connector"] for r in residuals})
    report: dict[str, Any] = {"aim": cfg.aim, "window": cfg.window, "connectors": {}}
    for c in connectors:
        mine = [r for r in residuals if r["connector"] == c]
        entry: dict[str, Any] = {"rows": {}}
        for policy in ("BC", "BC + residual"):
            entry["rows"][policy] = {poses: summarise(groups[(c, policy, poses)], poses)
                                     for poses in ("stored", "fresh") if (c, policy, poses) in groups}
        if mine:
            entry["training"] = {"seeds": [r["seed"] for r in mine], "env_steps": [r["env_steps"] for r in mine],
                                 "seconds": [r["seconds"] for r in mine],
                                 "extrapolation": extrapolate(mine, cfg.aim)}
        report["connectors"][c] = entry
    return report


def _cell(s: dict[str, Any] | None) -> str:
    if s is None:
        return "–"
    if s["poses"] == "stored":
        return f"{100 * s['mu_sr']:.1f} ± {100 * s['sigma_sr']:.1f} ({s['successes']}/{s['trials']})"
    low, high = s["wilson95"]
    return f"{100 * s['pooled_sr']:.1f} ({s['successes']}/{s['trials']}; {100 * low:.1f}–{100 * high:.1f})"


def _ratio(s: dict[str, Any] | None) -> str:
    value = None if s is None else s["time_ratio_vs_demonstrations"]
    return "–" if value is None else f"{value:.3f}"


def markdown(report: dict[str, Any]) -> str:
    lines = ["# finetune-rl report: BC against BC + residual", "",
             "Stored: the dataset's test poses, μ ± σ over seeds (successes / trials pooled). Fresh: pooled over the",
             "seeds' fresh poses, with the 95 % Wilson interval. t_bc / t_demo: stored, fresh (mean over seeds).", "",
             "| connector | policy | stored SR % | fresh SR % | t_bc / t_demo | env steps per seed | training s per seed |",
             "|---|---|---|---|---|---|---|"]
    for c, entry in report["connectors"].items():
        training = entry.get("training")
        for policy, rows in entry["rows"].items():
            steps = secs = "–"
            if policy == "BC + residual" and training:
                steps = ", ".join(f"{s:,}" for s in training["env_steps"])
                secs = ", ".join(f"{s:.0f}" for s in training["seconds"])
            lines.append(f"| {c} | {policy} | {_cell(rows.get('stored'))} | {_cell(rows.get('fresh'))} | "
                         f"{_ratio(rows.get('stored'))}, {_ratio(rows.get('fresh'))} | {steps} | {secs} |")
    lines += ["", f"Learning curve: training success (the stochastic policy) against env steps. A line through every "
              f"training episode's outcome in the last half (seeds pooled), extrapolated to {100 * report['aim']:.1f} % "
              "where its slope passes twice its standard error:", ""]
    for c, entry in report["connectors"].items():
        e = entry.get("training", {}).get("extrapolation")
        if not e or e["slope_per_100k"] is None:
            continue
        head = (f"- {c}: {100 * e['slope_per_100k']:+.2f} ± {100 * e['slope_se_per_100k']:.2f} points per 100k env "
                f"steps over {e['from_steps']:,.0f}–{e['to_steps']:,.0f} ({e['episodes']} episodes; the line ends at "
                f"{100 * e['at_end']:.1f} %)")
        if not e["rises"]:
            trend = "it falls (by more than 2 SE)" if e["slope_per_100k"] < -2 * e["slope_se_per_100k"] else \
                "it does not rise measurably"
            lines.append(head + f"; {trend}, so no extrapolation to the aim can be drawn")
        else:
            lines.append(head + f"; it would reach the aim at {e['steps_to_aim']:,.0f} env steps, about "
                         f"{e['hours_to_aim']:.1f} h per seed at the measured {e['env_steps_per_s']:.0f} env steps/s")
    lines.append("")
    lines.append("Per seed, stored SR %:")
    for c, entry in report["connectors"].items():
        for policy, rows in entry["rows"].items():
            if "stored" in rows:
                lines.append(f"- {c}, {policy}: " + ", ".join(f"{100 * v:.1f}" for v in rows["stored"]["per_seed"]))
    return "\n".join(lines) + "\n"


def plot(report: dict[str, Any], residuals: list[dict[str, Any]], path: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    names = [c for c, e in report["connectors"].items() if "training" in e]
    fig, axes = plt.subplots(1, max(1, len(names)), figsize=(4.6 * max(1, len(names)), 3.4), squeeze=False)
    for ax, c in zip(axes[0], names, strict=False):
        mine = [r for r in residuals if r["connector"] == c]
        end = min(r["env_steps"] for r in mine)
        grid = np.linspace(0, end, 100)
        curves = []
        for r in mine:
            x, y = windowed_success(r["steps"], r["success"], report["window"])
            if len(x):
                ax.plot(x / 1e3, 100 * y, lw=0.8, alpha=0.5, label=f"seed {r['seed']}")
                curves.append(np.interp(grid, x, y, left=np.nan))
        if curves:
            stacked = np.array(curves)
            seen = ~np.isnan(stacked).all(axis=0)  # before the first window closes no seed has a point
            ax.plot(grid[seen] / 1e3, 100 * np.nanmean(stacked[:, seen], axis=0), color="k", lw=2, label="mean")
        rows = report["connectors"][c]["rows"]
        for policy, color in (("BC", "tab:gray"), ("BC + residual", "tab:red")):
            if "fresh" in rows.get(policy, {}):
                f = rows[policy]["fresh"]
                ax.axhline(100 * f["pooled_sr"], color=color, ls="--", lw=1,
                           label=f"{policy}, fresh poses: {100 * f['pooled_sr']:.0f} %")
        ax.set_title(c, fontsize=9)
        ax.set_xlabel("env steps (thousands)")
        ax.set_ylabel("success %")
        ax.set_ylim(-2, 102)
        ax.legend(fontsize=6, loc="upper left")
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)


def write_report(cfg: FinetuneReportConfig) -> dict[str, Any]:
    residuals = [load_residual(p) for p in cfg.residuals]  # once, for the table and the figure
    report = build_report(cfg, residuals)
    write_files(cfg.out, "finetune_report", report, markdown(report), lambda path: plot(report, residuals, path))
    return report
