"""One-factor variants of a Table IV cell (issue 13's diagnosis of the model and the data).

    MUJOCO_GL=egl .venv/bin/python scripts/table4_variants.py docs/results/table4/variants \\
        runs/studies-cpu 2 D:0:k1 D:0:h1 D:0:head=transformer_encoder D:0:demos300

Each argument is CONNECTOR:SEED:VARIANT, where VARIANT changes one thing in the `cpu` scale's
Table IV cell (positioning setup, 108 demos on 3x6x6 with N = 10, k = h = 10, FF/FF):

| variant | what changes |
|---|---|
| `base` | nothing: the Table IV cell itself |
| `k1`, `k5` | the history k = 1 or 5 |
| `h1` | the horizon h = 1 |
| `head=NAME` | the action head (policy/heads.py's ACTION_HEADS) |
| `demos300` | the paper's Table IV data: 300 demos on 3x10x10, N = 30 (the same stored test poses) |

The cells are the study runner's own (`experiments/studies.bc_cell`), so a dataset in WORK is
shared with the `study connectors` cells of the same key, a finished cell is reused, and the
results land in OUT/cells/<key>.json, one file per cell, as soon as each finishes.
"""

from __future__ import annotations

import multiprocessing
import signal
import sys
from pathlib import Path

from connector_bc.experiments.backends import LocalBackend, raise_terminated
from connector_bc.experiments.cells import CellContext, Paths
from connector_bc.experiments.scales import get_scale
from connector_bc.experiments.studies import POSITIONING_SETUP, bc_cell, dataset

TABLE4_HISTORY = TABLE4_HORIZON = 10
"""k and h of the Table IV cells (the paper's §IV-D configuration)."""


def variant_cell(scale, connector: str, seed: int, variant: str):
    grid, val = scale.connectors_grid, scale.connectors_val
    options: dict = {"history": TABLE4_HISTORY, "horizon": TABLE4_HORIZON}
    if variant == "demos300":
        grid, val = scale.grid_300, scale.val_300
    elif variant in ("k1", "k5"):
        options["history"] = int(variant[1:])
    elif variant == "h1":
        options["horizon"] = 1
    elif variant.startswith("head="):
        options["head"] = variant.removeprefix("head=")
    elif variant != "base":
        raise SystemExit(f"table4_variants: unknown variant {variant!r}; known: base, k1, k5, h1, head=NAME, demos300")
    return bc_cell(scale, dataset(scale, connector, POSITIONING_SETUP, grid, val), seed, **options)


def stop_handler():
    """The driver's SIGTERM / SIGINT handler. The first signal stops gracefully: SIGTERM takes the
    backend's stop path (it forwards SIGINT to the workers, which save a resumable state), SIGINT a
    plain KeyboardInterrupt (Ctrl-C reached the workers through the process group already; a second
    SIGINT would cut their save short). The backend then waits for the workers to end. A second
    signal of either kind means now: it terminates the workers, so that none outlives the driver
    (a slow save, or a SIGINT that reached this process alone, would keep it waiting), and the
    first stop ends as they exit. Installed for SIGINT too, so a driver started with `&` (SIGINT
    ignored) takes `kill -INT` as well."""
    seen: list[int] = []

    def stop(signum, frame) -> None:
        seen.append(signum)
        if len(seen) == 1:
            if signum == signal.SIGTERM:
                raise_terminated(signum, frame)
            raise KeyboardInterrupt
        for child in multiprocessing.active_children():  # the pool's workers
            child.terminate()

    return stop


def main(argv: list[str]) -> None:
    if len(argv) < 4:
        raise SystemExit(__doc__)
    out, work, workers = Path(argv[0]), Path(argv[1]), int(argv[2])
    scale = get_scale("cpu")
    cells = []
    for item in argv[3:]:
        connector, seed, variant = item.split(":")
        cells.append(variant_cell(scale, connector, int(seed), variant))
        print(item, cells[-1].key, flush=True)

    def done(cell, result, error) -> None:
        rate = None if result is None else result["eval"]["success_rate"]
        print(cell.data.connector, cell.seed, cell.key, f"k={cell.history} h={cell.horizon} head={cell.head}",
              "SR", rate, "error", error, flush=True)

    # SIGTERM must take the backend's stop path (as `connector-bc study` does): by default it kills
    # this driver only and leaves its spawned workers training on. One handler for both signals: it
    # counts them (stop_handler says how).
    stop = stop_handler()
    signal.signal(signal.SIGTERM, stop)
    signal.signal(signal.SIGINT, stop)
    try:
        LocalBackend(workers=workers, threads=1).run(cells, CellContext(paths=Paths(out, work), device="cpu", threads=1),
                                                     done)
    except KeyboardInterrupt:
        raise SystemExit("table4_variants: stopped; finished cells are kept and training runs resume") from None


if __name__ == "__main__":
    main(sys.argv[1:])
