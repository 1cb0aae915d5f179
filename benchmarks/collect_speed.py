"""Collection speed: demos per minute with the human-like expert at 96 and 224 px.

Runs `connector-bc collect` (the real command, env + expert + zarr store) on a small grid in a temp
dir and reports demos/min, steps/s and the expert's step counts.

    .venv/bin/python benchmarks/collect_speed.py [--grid 1,3,4] [--connector car_door]
"""

from __future__ import annotations

import argparse
import contextlib
import io
import tempfile
import time
from pathlib import Path

from connector_bc.data.store import DemoStore
from connector_bc.demos.commands import collect


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--grid", default="1,3,4")
    parser.add_argument("--connector", default="car_door")
    parser.add_argument("--sizes", default="96,224")
    args = parser.parse_args()
    rows = []
    with tempfile.TemporaryDirectory() as tmp:
        for size in (int(s) for s in args.sizes.split(",")):
            out = Path(tmp) / f"c{size}"
            argv = ["--connector", args.connector, "--grid", args.grid, "--out", str(out),
                    "--image-size", str(size), "--val", "0", "--test", "0"]  # fmt: skip
            t0 = time.perf_counter()
            with contextlib.redirect_stdout(io.StringIO()), contextlib.redirect_stderr(io.StringIO()):
                rc = collect(argv, prog="collect")
            wall = time.perf_counter() - t0
            if rc != 0:
                raise SystemExit(f"collect failed with exit code {rc}")
            store = DemoStore.open(out)
            attempts = store.n_episodes + len(store.failed_table()["attempt"])
            rows.append((size, store.n_episodes, attempts, store.n_steps, wall))
    print(f"{'px':>4} {'demos':>6} {'attempts':>8} {'demos/min':>10} {'steps/s':>8} {'mean steps':>10}")
    for size, demos, attempts, steps, wall in rows:
        print(f"{size:>4} {demos:>6} {attempts:>8} {60 * demos / wall:>10.0f} {steps / wall:>8.0f} {steps / max(1, demos):>10.1f}")


if __name__ == "__main__":
    main()
