"""``connector-bc dataset info PATH``, ``dataset validate PATH`` and ``dataset export|import``."""

from __future__ import annotations

import json
import sys
from dataclasses import dataclass
from pathlib import Path
from typing import Literal

import tyro

_USAGE = ("usage: {prog} {{info,validate}} PATH [--json] [--deep]\n"
          "       {prog} {{export,import}} PATH --format lerobot --out OUT")


@dataclass
class InfoArgs:
    """Print a summary of a demonstration store."""

    path: tyro.conf.Positional[Path]
    """The store directory."""
    json: bool = False
    """Print the summary as JSON."""


@dataclass
class ValidateArgs:
    """Check a demonstration store's integrity; exit code 1 when any problem is found."""

    path: tyro.conf.Positional[Path]
    """The store directory."""
    deep: bool = False
    """Also decode every chunk and compare every episode's checksum (reads the whole store)."""


@dataclass
class ExportArgs:
    """Write a store as a LeRobot v3.0 dataset (data/lerobot.py says what maps to what)."""

    path: tyro.conf.Positional[Path]
    """The store directory."""
    out: Path
    """The dataset directory to create (must not exist)."""
    format: Literal["lerobot"] = "lerobot"
    """The dataset format; LeRobot v3.0 is the one there is."""


@dataclass
class ImportArgs:
    """Make a store from a LeRobot v3.0 dataset whose features map onto ours."""

    path: tyro.conf.Positional[Path]
    """The LeRobot dataset directory (the one with meta/info.json)."""
    out: Path
    """The store directory to create (must not exist)."""
    format: Literal["lerobot"] = "lerobot"
    """The dataset format."""
    connector: str = "unknown"
    """Connector name of every episode, where the dataset does not say (not one of our exports)."""
    setup: str = "unknown"
    """Setup of every episode, where the dataset does not say."""
    source: Literal["expert", "spacemouse", "keyboard", "policy"] = "spacemouse"
    """Who acted, where the dataset does not say; LeRobot datasets are mostly teleoperated."""


def _fmt_stats(stats: dict[str, float]) -> str:
    if not stats:
        return "-"
    return ", ".join(f"{k} {v:.1f}" if k == "mean" else f"{k} {v:g}" for k, v in stats.items())


NOT_RECORDED = "unknown (not recorded)"
"""What ``dataset info`` says of a store made before ``collect`` recorded the value."""


def _fmt_realism(realism: dict | None) -> str:
    if realism is None:
        return NOT_RECORDED
    values = realism["values_id"].partition("@")[2] if realism["values_id"] else "not readable"
    return f"{realism['spec']}  (values {values})"


def info(argv: list[str], prog: str) -> int:
    from connector_bc.data.info import summarize_store
    from connector_bc.data.store import StoreError

    args = tyro.cli(InfoArgs, args=argv, prog=prog)
    try:
        summary = summarize_store(args.path)
    except (StoreError, FileNotFoundError, KeyError) as exc:
        print(f"{prog}: {exc} (run `connector-bc dataset validate {args.path}`)", file=sys.stderr)
        return 1
    if args.json:
        print(json.dumps(summary, indent=2))
        return 0
    h, w = summary["image_size"]
    lines = [
        f"store            {summary['path']}  (format v{summary['format_version']})",
        f"episodes         {summary['episodes']}  ({summary['steps']} steps)",
        f"image size       {h}x{w}",
        f"realism          {_fmt_realism(summary['realism'])}",
        f"demonstrator     {summary['demonstrator'] or NOT_RECORDED}",
        f"steps/episode    {_fmt_stats(summary['step_stats'])}",
    ]
    for split, stats in summary["step_stats_by_split"].items():
        lines.append(f"  {split:<14} {_fmt_stats(stats)}")
    for name in ("splits", "connectors", "setups", "sources"):
        value = ", ".join(f"{k} {v}" for k, v in summary[name].items()) or "-"
        lines.append(f"{name:<16} {value}")
    a = summary["actor_steps"]
    lines.append(f"interventions    {summary['interventions']} episodes  (operator {a['intervention_operator']} "
                 f"steps, policy {a['intervention_policy']} steps)")
    lines.append(f"steps by actor   operator {a['operator']}, policy {a['policy']}")
    modes = ", ".join(f"{k} {v}" for k, v in summary["failure_modes"].items())
    lines.append(f"failed attempts  {summary['failed_attempts']}" + (f"  ({modes})" if modes else ""))
    lines.append("planned poses    " + ", ".join(f"{k} {v}" for k, v in summary["planned_poses"].items()))
    if summary["planner"]:
        lines.append(f"planner          {json.dumps(summary['planner'])}")
    print("\n".join(lines))
    return 0


def validate(argv: list[str], prog: str) -> int:
    from connector_bc.data.validate import validate_store

    args = tyro.cli(ValidateArgs, args=argv, prog=prog)
    report = validate_store(args.path, deep=args.deep)
    for note in report.notes:
        print(f"note: {note}")
    for problem in report.problems:
        print(f"problem: {problem}")
    if report.ok:
        print(f"{args.path}: OK")
        return 0
    print(f"{args.path}: {len(report.problems)} problem(s)", file=sys.stderr)
    return 1


def export(argv: list[str], prog: str) -> int:
    from connector_bc.data.lerobot import export_lerobot

    args = tyro.cli(ExportArgs, args=argv, prog=prog)
    done = export_lerobot(args.path, args.out)
    print(f"{done.out}: LeRobot v3.0 dataset, {done.episodes} episodes, {done.frames} frames at {done.fps} fps "
          f"({done.data_files} data file(s), {done.video_files} video file(s))")
    return 0


def import_(argv: list[str], prog: str) -> int:
    from connector_bc.data.lerobot import import_lerobot

    args = tyro.cli(ImportArgs, args=argv, prog=prog)
    done = import_lerobot(args.path, args.out, connector=args.connector, setup=args.setup, source=args.source)
    line = f"{done.out}: {done.episodes} episodes, {done.frames} steps"
    if done.checksums_known:
        line += f"; {done.checksums_matched}/{done.checksums_known} episode checksums equal the exported store's"
    print(line)
    return 0


_SUBCOMMANDS = {"info": info, "validate": validate, "export": export, "import": import_}


def dataset(argv: list[str], prog: str) -> int:
    """Dispatch ``dataset info|validate|export|import``."""
    if not argv or argv[0] in ("-h", "--help") or argv[0] not in _SUBCOMMANDS:
        out = sys.stdout if argv and argv[0] in ("-h", "--help") else sys.stderr
        print(_USAGE.format(prog=prog), file=out)
        if argv and argv[0] not in ("-h", "--help"):
            print(f"{prog}: unknown subcommand {argv[0]!r}; known: {', '.join(_SUBCOMMANDS)}", file=out)
        return 0 if out is sys.stdout else 2
    return _SUBCOMMANDS[argv[0]](argv[1:], prog=f"{prog} {argv[0]}")
