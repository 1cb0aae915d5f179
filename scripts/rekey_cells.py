"""Move finished study cells to the keys of today's code, where their results still hold.

Since a realism profile enters a cell's key by its values (``realism_values``, see
experiments/cells.py), cells finished before that carry keys made from the spec string. This script
recomputes each cell's key; a cell whose profile is not ``ideal`` moves only when the values its
dataset was collected under (the store's ``realism_profile``) equal what its spec resolves to today.
A cell of an older calibration round keeps its old key and is never reused for the new values.

    python scripts/rekey_cells.py --out docs/results/studies/cpu-hardware --work runs/studies-cpu-hardware

The result JSON moves to its new key (old file removed), the run folder is renamed, and the dataset
gets its new name as symlinks to the store (runs record the store's absolute path).
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

from connector_bc.data.store import DemoStore
from connector_bc.experiments.cells import Paths, cell_from_config, stable_hash, write_json_atomic
from connector_bc.sim.realism import realism_from_attrs, resolve_realism


def _old_dataset_name(data: dict) -> str:
    grid = data["grid"].replace(",", "x")
    return f"{data['connector']}-{data['setup']}-{grid}-{data['image_size']}px-{stable_hash(data, 8)}"


def rekey(paths: Paths, dry_run: bool) -> list[tuple[str, str, str]]:
    """(old key, new key or '', what happened) for every cell under ``paths.cells``."""
    rows = []
    for path in sorted(paths.cells.glob("*.json")):
        result = json.loads(path.read_text())
        old, cell = path.stem, cell_from_config(result["config"])
        if cell.key == old:
            rows.append((old, "", "current"))
            continue
        data = result["config"]["data"]
        today = resolve_realism(cell.data.realism).values_id
        if "realism_values" in data and data["realism_values"] != today:
            # Keyed by values already, and its spec means other values today (the defaults moved).
            rows.append((old, "", f"kept: made with {data['realism_values']}, {data['realism']!r} is {today} today"))
            continue
        if "realism_values" not in data and data.get("realism", "ideal") != "ideal":
            store = paths.datasets / f"{_old_dataset_name(data)}.zarr"
            if not store.exists():
                rows.append((old, "", f"kept: no store {store.name} to read its profile from"))
                continue
            collected = realism_from_attrs(DemoStore.open(store, mode="r").attrs)
            if collected.values_id != today:
                rows.append((old, "", f"kept: collected as {collected.values_id}, {data['realism']!r} is {today} today"))
                continue
            if not dry_run:
                for suffix in (".zarr", ".json"):
                    link = paths.datasets / f"{cell.data.name}{suffix}"
                    if not link.exists():
                        link.symlink_to(store.with_suffix(suffix).name)
        new = cell.key
        if paths.result(new).exists() or (paths.runs / new).exists():
            rows.append((old, "", f"kept: {new} exists already"))  # never overwrite a result
            continue
        if not dry_run:
            if (paths.runs / old).exists():
                (paths.runs / old).rename(paths.runs / new)
            write_json_atomic(paths.result(new), {**result, "key": new, "config": cell.config()})
            path.unlink()
        rows.append((old, new, "moved"))
    return rows


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", type=Path, required=True)
    parser.add_argument("--work", type=Path, default=None)
    parser.add_argument("--dry-run", action="store_true")
    args = parser.parse_args()
    for old, new, what in rekey(Paths(args.out, args.work), args.dry_run):
        print(f"{old} -> {new or old}: {what}")


if __name__ == "__main__":
    main()
