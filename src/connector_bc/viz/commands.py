"""``connector-bc view RUN_OR_STORE [--episode N]`` (viz/rerun_view.py says what it shows)."""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import tyro


@dataclass
class ViewArgs:
    """Log one episode of a store or run log to Rerun (camera, wrench and target wrench, TCP pose,
    actor, outcome). Without a display it saves an .rrd file and says how to open it."""

    path: tyro.conf.Positional[Path]
    """A demonstration store, a run log, or a `robot run --out` folder (runlog.zarr)."""
    episode: int = 0
    """The episode index (see `connector-bc dataset info`)."""
    save: Path | None = None
    """Save the recording to this .rrd file instead of opening a viewer. Without a display the
    default is ./<store name>_episode<N>.rrd."""


def view(argv: list[str], prog: str) -> int:
    from connector_bc.viz.rerun_view import how_to_open, log_store_episode, new_recording, open_viewer_or_save, resolve_store

    args = tyro.cli(ViewArgs, args=argv, prog=prog)
    store_path = resolve_store(args.path)
    name = store_path.name.removesuffix(".zarr")
    rec = new_recording(f"{name}_episode{args.episode}")
    meta = log_store_episode(rec, store_path, args.episode)  # buffered until the sink is set
    written = open_viewer_or_save(rec, Path(f"{name}_episode{args.episode}.rrd"), args.save)
    rec.disconnect()  # flushes and closes the file, footer included
    outcome = "success" if meta["success"] else "failure"
    print(f"{store_path}: episode {args.episode}, {meta['steps']} steps, {meta['source']}, {outcome}")
    print(how_to_open(written) if written else "logged to the Rerun viewer")
    return 0
