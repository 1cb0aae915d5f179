"""Count the import cycles and the upward imports of connector_bc (issue 40).

    python scripts/import_graph.py [--src DIR] [--config pyproject.toml] [--list]

It builds the module graph with grimp (the graph import-linter checks), lazy imports inside
functions and ``TYPE_CHECKING`` imports included, as import-linter counts them, and reports:

- **cycles**: the strongly connected components of more than one module and the elementary cycles
  in them (module level), and the same for the top-level packages (``connector_bc.X``);
- **upward imports**: every direct import (importer -> imported module, one per pair, with its line
  numbers) from a lower layer of the layers contract in ``--config`` to a higher one, or between
  two independent siblings of one layer (``a | b``). Those the contract's ``ignored_imports`` lists
  are counted apart.

The cycles are found with networkx (installed with torch). ``--src`` reads another checkout's
package (e.g. an older commit, ``git archive C src | tar -x -C DIR``) against the same layers, so
the counts before and after a change use one definition.
"""

from __future__ import annotations

import argparse
import fnmatch
import sys
import tomllib
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


def layers_contract(config: Path) -> dict:
    contracts = tomllib.loads(config.read_text())["tool"]["importlinter"]["contracts"]
    return next(c for c in contracts if c["type"] == "layers")


def parse_layers(layers: list[str]) -> list[list[str]]:
    """Highest first (import-linter's order); each layer a list of sibling modules."""
    out = []
    for layer in layers:
        if ":" in layer:
            raise ValueError(f"non-independent siblings ({layer!r}) are not handled here")
        out.append([m.strip() for m in layer.split("|")])
    return out


def place(module: str, layers: list[list[str]]) -> tuple[int, str] | None:
    """(level, sibling) of a module: level 0 is the lowest layer; None outside every layer."""
    for i, layer in enumerate(reversed(layers)):
        for sibling in layer:
            if module == sibling or module.startswith(sibling + "."):
                return i, sibling
    return None


def is_ignored(importer: str, imported: str, ignores: list[str]) -> bool:
    for rule in ignores:
        a, b = (s.strip() for s in rule.split("->"))
        if fnmatch.fnmatchcase(importer, a.replace("**", "*")) and fnmatch.fnmatchcase(imported, b.replace("**", "*")):
            return True
    return False


def cycles(edges: set[tuple[str, str]]) -> tuple[list[list[str]], list[list[str]]]:
    """(strongly connected components of more than one node, the elementary cycles in them)."""
    import networkx as nx

    graph = nx.DiGraph(list(edges))
    components = sorted((sorted(c) for c in nx.strongly_connected_components(graph) if len(c) > 1))
    found = []
    for component in components:
        found += [c for c in nx.simple_cycles(graph.subgraph(component))]
    return components, sorted(found)


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--src", type=Path, default=ROOT / "src", help="the directory that holds connector_bc/")
    parser.add_argument("--config", type=Path, default=ROOT / "pyproject.toml", help="where the layers contract is")
    parser.add_argument("--list", action="store_true", help="list every cycle and upward import")
    args = parser.parse_args(argv)

    sys.path.insert(0, str(args.src.resolve()))
    import grimp

    graph = grimp.build_graph("connector_bc", include_external_packages=False, cache_dir=None)
    contract = layers_contract(args.config)
    layers = parse_layers(contract["layers"])
    ignores = contract.get("ignored_imports", contract.get("ignore_imports", []))

    edges: set[tuple[str, str]] = set()
    for module in graph.modules:
        for imported in graph.find_modules_directly_imported_by(module):
            edges.add((module, imported))
    top = {(".".join(a.split(".")[:2]), ".".join(b.split(".")[:2])) for a, b in edges}
    top = {(a, b) for a, b in top if a != b}

    upward, ignored = [], []
    for importer, imported in sorted(edges):
        a, b = place(importer, layers), place(imported, layers)
        if a is None or b is None or a[1] == b[1]:
            continue
        if a[0] <= b[0]:  # lower to higher, or across independent siblings
            lines = sorted({d["line_number"] for d in graph.get_import_details(importer=importer, imported=imported)})
            row = f"{importer} -> {imported} (l.{', '.join(map(str, lines))})"
            (ignored if is_ignored(importer, imported, ignores) else upward).append(row)

    components, module_cycles = cycles(edges)
    top_components, top_cycles = cycles(top)
    print(f"source: {args.src}  ({len(graph.modules)} modules, {len(edges)} direct imports)")
    print(f"module cycles: {len(module_cycles)} elementary, in {len(components)} strongly connected components")
    if args.list:
        for cycle in module_cycles:
            print("    " + " -> ".join([*cycle, cycle[0]]))
    print(f"package cycles (connector_bc.X): {len(top_cycles)} elementary, in {len(top_components)} components")
    if args.list:
        for cycle in top_cycles:
            print("    " + " -> ".join([*cycle, cycle[0]]))
    print(f"upward imports: {len(upward)} not ignored, {len(ignored)} in ignored_imports "
          f"({len(upward) + len(ignored)} in all)")
    if args.list:
        for row in upward:
            print("    " + row)
        for row in ignored:
            print("    ignored: " + row)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
