"""``connector-bc study NAME --out DIR ...`` and ``connector-bc study report DIR``."""

from __future__ import annotations

import shlex
import signal
import sys
from dataclasses import dataclass
from pathlib import Path
from typing import Literal

import tyro

_USAGE = """usage: {prog} NAME[,NAME...] --out DIR [--scale cpu|paper|tiny] [--seeds 0,1,2] [--trials 30]
                 [--realism ideal|hardware[:FACTOR=on|off,...]] [--eval-poses fresh|stored]
                 [--rows PATTERNS] [--work DIR]
                 [--backend local|ray] [--address HOST:PORT] [--workers N] [--threads T] [--dry-run]
       {prog} report DIR

studies: {studies}
Run `{prog} NAME --help` for every option."""


@dataclass
class StudyArgs:
    """Run a study of the paper (§IV) in the twin: only the cells that are missing under OUT, then
    its report (OUT/report/<study>.md, .csv, .png/.pdf, index.html)."""

    out: Path
    """The study folder: cells/ (one JSON per cell), studies/ (manifests), report/; and datasets/, runs/
    unless --work is given."""
    scale: Literal["cpu", "paper", "tiny"] = "cpu"
    """paper = the exact protocol (224 px, torchvision backbones); cpu = the documented 2-core reduction;
    tiny = a smoke test."""
    seeds: str | None = None
    """Comma-separated training seeds; default: the scale's (0,1,2)."""
    trials: int | None = None
    """J test trials per cell; default: the scale's (30)."""
    backend: Literal["local", "ray"] = "local"
    address: str | None = None
    """--backend ray: the cluster address for ray.init (default: start a local instance)."""
    workers: int | None = None
    """--backend local: worker processes; default: cores - 1, at least 1 (1 on 2 cores)."""
    threads: int = 1
    """--backend local: torch threads per worker (keep workers x threads <= cores)."""
    cpus_per_cell: float | None = None
    """--backend ray: CPUs per cell; default: the scale's (cpu 1, paper 4)."""
    gpus_per_cell: float | None = None
    """--backend ray: GPUs per cell; default: the scale's (cpu 0, paper 1)."""
    work: Path | None = None
    """Where the big files go (datasets/, runs/); default: OUT. Keep OUT small to commit it."""
    device: str = "auto"
    """Training device: auto | cpu | cuda."""
    realism: str | None = None
    """The twin's realism profile for every cell (sim/realism.py): ideal (default) | hardware, with
    --realism.FACTOR on|off. Use a separate --out per profile: the report tables are per study."""
    eval_poses: Literal["fresh", "stored"] = "fresh"
    """fresh: J test poses per seed from their own stream (seed 1000 + s), shared by the rows of a
    seed; stored: the dataset's J stored poses for every seed (the mode of the committed cells, to
    re-read them)."""
    random_init: bool = False
    """paper scale: random-init backbones instead of pretrained weights (printed as a reduction)."""
    backbones: str | None = None
    """Comma-separated vision backbones: run only these rows of Table I (the backbones study), e.g.
    small_cnn,squeezenet1_1; the rest are listed as not run in the report header. Default: all."""
    rows: str | None = None
    """Comma-separated shell patterns: run only the cells of the rows they match, e.g. --rows
    'hardware - *' for the realism study's ablations, or the demos study's m: --rows 10,25,50
    (the report lists the rest as missing). ROW@CONNECTOR runs a row on matching connectors only:
    --rows 'ROI crop*@D'."""
    dry_run: bool = False
    """List the missing cells (of every stage that can be planned from the results so far); run nothing."""
    report: bool = True
    """Re-render OUT/report after every finished cell and at the end."""


@dataclass
class ReportArgs:
    """Render every study under DIR: per study markdown, CSV and figures, and one index.html with the
    "does the finding hold in the twin?" line of every paper claim."""

    dir: tyro.conf.Positional[Path]
    """A study folder (the --out of `connector-bc study`), or a folder of them (one per realism
    profile, e.g. docs/results/studies): then one page lines the profiles up beside the paper."""
    to: Path | None = None
    """Where to write the report; default: DIR/report."""


def _names(text: str | None) -> tuple[str, ...] | None:
    return None if text is None else tuple(n.strip() for n in text.split(",") if n.strip())


def _seeds(text: str | None) -> tuple[int, ...] | None:
    if text is None:
        return None
    try:
        seeds = tuple(int(s) for s in text.split(",") if s.strip())
    except ValueError:
        raise ValueError(f"--seeds {text!r}: expected comma-separated integers, e.g. 0,1,2") from None
    if not seeds or len(set(seeds)) != len(seeds):
        raise ValueError(f"--seeds {text!r}: expected distinct integers, e.g. 0,1,2")
    return seeds


def _paper_report(args: ReportArgs, prog: str) -> int:
    from connector_bc.experiments.paper_report import render, study_folders

    if not args.dir.is_dir() or not study_folders(args.dir):
        print(f"{prog}: {args.dir} has no studies/ folder and no study folder inside; run `connector-bc study NAME "
              f"--out {args.dir}` first", file=sys.stderr)
        return 2
    written = render(args.dir, args.to)
    for row in written["claims"]:
        verdicts = ", ".join(f"{label}: {row[label].verdict if label in row else 'not run'}" for label in written["labels"])
        print(f"{row['id']}: {verdicts}")
    print(f"report: {written['index']} ({', '.join(f.label + ' = ' + str(f.path) for f in written['folders'])})")
    return 0


def report(argv: list[str], prog: str) -> int:
    from connector_bc.experiments.report import write_report

    args = tyro.cli(ReportArgs, args=argv, prog=prog)
    if not (args.dir / "studies").is_dir():
        return _paper_report(args, prog)
    written = write_report(args.dir, report_dir=args.to)
    for claim in written["claims"]:
        print(f"[{claim.verdict}] {claim.id}: {claim.detail}")
    print(f"report: {written['index']} ({', '.join(written['studies'])})")
    return 0


def run(argv: list[str], prog: str, name: str) -> int:
    from connector_bc.experiments.backends import LocalBackend, RayBackend, default_workers, raise_terminated
    from connector_bc.experiments.cells import Paths
    from connector_bc.experiments.report import write_report
    from connector_bc.experiments.scales import get_scale
    from connector_bc.experiments.studies import resolve_studies, run_studies

    args = tyro.cli(StudyArgs, args=argv, prog=prog)
    try:
        scale = get_scale(args.scale).with_overrides(seeds=_seeds(args.seeds), trials=args.trials,
                                                     random_init=args.random_init, realism=args.realism,
                                                     backbones=_names(args.backbones), eval_poses=args.eval_poses)
        studies = resolve_studies(name)
    except ValueError as exc:
        print(f"{prog}: {exc}", file=sys.stderr)
        return 2
    if args.backend == "ray":
        backend = RayBackend(address=args.address,
                             cpus_per_cell=args.cpus_per_cell if args.cpus_per_cell is not None else scale.cpus_per_cell,
                             gpus_per_cell=args.gpus_per_cell if args.gpus_per_cell is not None else scale.gpus_per_cell)
    else:
        backend = LocalBackend(workers=args.workers or default_workers(), threads=args.threads)
    command = shlex.join(["connector-bc", "study", name, *argv])
    names = [s.name for s in studies] + ["mse-vs-success"]

    def render() -> None:  # after every cell: the report stays current while a long study runs
        try:
            write_report(args.out, names=names)
        except Exception as exc:  # noqa: BLE001 - a report bug must not stop the cells
            print(f"{prog}: report failed ({type(exc).__name__}: {exc}); the cells are safe", file=sys.stderr)

    previous = signal.signal(signal.SIGTERM, raise_terminated)
    try:
        summary = run_studies([s.name for s in studies], scale, Paths(args.out, args.work), backend,
                              command=command, device=args.device, dry_run=args.dry_run,
                              after_cell=render if args.report else None, rows=_names(args.rows))
    except KeyboardInterrupt:
        print(f"{prog}: stopped; finished cells are kept and training runs resume. Continue with: {command}",
              file=sys.stderr)
        return 130
    finally:
        signal.signal(signal.SIGTERM, previous)
    if args.dry_run:
        return 0
    print(f"{summary['ran']} cells run, {summary['skipped']} reused, {len(summary['failed'])} failed")
    if args.report:
        written = write_report(args.out, names=names)
        for claim in written["claims"]:
            print(f"[{claim.verdict}] {claim.id}: {claim.detail}")
        print(f"report: {written['index']}")
    if summary["failed"]:
        print(f"{prog}: {len(summary['failed'])} cell(s) failed; re-run the same command to retry them:",
              file=sys.stderr)
        for key, error in summary["failed"].items():
            print(f"  {key}: {error}", file=sys.stderr)
        return 1
    return 0


def study(argv: list[str], prog: str) -> int:
    """Dispatch ``study NAME ...`` and ``study report DIR``."""
    from connector_bc.experiments.studies import STUDY_NAMES

    if not argv or argv[0] in ("-h", "--help"):
        print(_USAGE.format(prog=prog, studies=", ".join(STUDY_NAMES)))
        return 0
    name, rest = argv[0], argv[1:]
    if name == "report":
        return report(rest, prog=f"{prog} report")
    unknown = [n for n in name.split(",") if n.strip() and n.strip() not in STUDY_NAMES]
    if unknown or not name.strip(","):
        print(f"{prog}: unknown study {name!r}; known: {', '.join(STUDY_NAMES)}, several joined by commas "
              "(or `report DIR`)", file=sys.stderr)
        return 2
    return run(rest, prog=f"{prog} {name}", name=name)
