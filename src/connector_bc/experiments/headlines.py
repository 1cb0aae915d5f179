"""The staleness check of the README's numbers (issue 39): every headline number is registered in
``docs/results/headlines.toml`` with the document that prints it and the committed JSON it comes
from, and this module lists those whose JSON was made under other numerics than today's
(connector_bc/numerics.py), or carries no version at all.

A source is a result JSON (the quickstart's ``result.json``, which records ``provenance``), one
cell JSON, or a study manifest (``studies/<name>.json``), whose finished cells are all checked.

    python -m connector_bc.experiments.headlines [--root .]
"""

from __future__ import annotations

import argparse
import json
import sys
import tomllib
from collections import Counter
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from connector_bc.numerics import NUMERICS_VERSION, numerics_of

REGISTRY = Path("docs/results/headlines.toml")


@dataclass(frozen=True)
class Headline:
    doc: str
    text: str
    source: str
    what: str


@dataclass(frozen=True)
class Check:
    headline: Headline
    in_doc: bool
    versions: dict[int, int]
    """numerics version -> records of the source under it."""
    problem: str = ""

    @property
    def stale(self) -> bool:
        return bool(self.problem) or any(v != NUMERICS_VERSION for v in self.versions)


def load_registry(root: Path) -> list[Headline]:
    path = root / REGISTRY
    data = tomllib.loads(path.read_text())
    out = []
    for i, item in enumerate(data.get("headline", [])):
        missing = [f for f in ("doc", "text", "source", "what") if f not in item]
        if missing:
            raise ValueError(f"{path}: headline[{i}]: no {missing[0]!r} field")
        out.append(Headline(item["doc"], item["text"], item["source"], item["what"]))
    return out


def _records(path: Path) -> list[dict[str, Any]]:
    data = json.loads(path.read_text())
    if "entries" in data:  # a study manifest: its finished cells, trained ones (numerics are training's)
        cells = path.parent.parent / "cells"
        found = [json.loads((cells / f"{e['key']}.json").read_text()) for e in data["entries"]
                 if (cells / f"{e['key']}.json").is_file()]
        return [r for r in found if r.get("kind") == "bc"]
    return [data.get("provenance", data)]


def check(root: Path = Path(".")) -> list[Check]:
    root = Path(root)
    out = []
    for h in load_registry(root):
        doc = root / h.doc
        in_doc = doc.is_file() and h.text in doc.read_text()
        source = root / h.source
        if not source.is_file():
            out.append(Check(h, in_doc, {}, f"no source {h.source}"))
            continue
        records = _records(source)
        versions = dict(Counter(numerics_of(r) for r in records))
        out.append(Check(h, in_doc, versions, "" if records else f"{h.source}: no finished record"))
    return out


def describe(c: Check) -> str:
    versions = ", ".join(f"{n} under numerics {v}" for v, n in sorted(c.versions.items())) or "no records"
    state = "STALE" if c.stale else "current"
    return f"{state}: {c.headline.doc}: {c.headline.what} ({c.headline.text!r}) <- {c.headline.source}: " + \
           (c.problem or versions)


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--root", type=Path, default=Path("."))
    args = parser.parse_args(argv)
    checks = check(args.root)
    for c in checks:
        print(describe(c))
    absent = [c for c in checks if not c.in_doc]
    for c in absent:
        print(f"error: {c.headline.doc} no longer prints {c.headline.text!r} ({c.headline.what}): update "
              f"{REGISTRY}", file=sys.stderr)
    stale = sum(c.stale for c in checks)
    print(f"{len(checks)} headline numbers, {stale} stale (today's numerics: {NUMERICS_VERSION})")
    return 1 if absent else 0


if __name__ == "__main__":
    raise SystemExit(main())
