"""A PNG of one episode of a saved Rerun recording, for a note where no viewer opens.

    python scripts/rrd_to_png.py REC.rrd OUT.png [--prefix /expert/trial_000]

Not a screenshot of the Rerun viewer (it needs a display): the entities are read back from the
.rrd with rerun's own reader (rerun.chunk.RrdReader) and drawn with matplotlib in the viewer's
layout: camera frames, the measured and target wrench, the TCP pose depth, and the outcome.
"""

from __future__ import annotations

import argparse
from collections import defaultdict

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
import rerun as rr  # noqa: E402


def read(path: str) -> dict[str, dict[str, list]]:
    """entity -> column -> values, for the non-static chunks."""
    out: dict[str, dict[str, list]] = defaultdict(lambda: defaultdict(list))
    for chunk in rr.chunk.RrdReader(path).stream().collect().stream():
        if chunk.is_static:
            continue
        batch = chunk.to_record_batch()
        for name in batch.schema.names:
            if name in ("log_time", "time"):  # timestamps / durations; the plots use the step
                continue
            out[chunk.entity_path][name].extend(batch.column(batch.schema.names.index(name)).to_pylist())
    return out


def series(ent: dict, name: str) -> tuple[np.ndarray, np.ndarray]:
    e = ent[name]
    order = np.argsort(e["step"])
    return np.asarray(e["step"])[order], np.concatenate(e["Scalars:scalars"])[order]


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("rrd")
    ap.add_argument("png")
    ap.add_argument("--prefix", default=None, help="entity prefix of the episode (default: the first)")
    args = ap.parse_args()
    ent = read(args.rrd)
    prefix = args.prefix or sorted(k for k in ent if k.endswith("/camera"))[0].removesuffix("/camera")
    cam = ent[f"{prefix}/camera"]
    steps = np.asarray(cam["step"])
    fmt = cam["Image:format"][0][0]  # one image per row
    h, w = int(fmt["height"]), int(fmt["width"])
    frames = [np.asarray(b[0], dtype=np.uint8).reshape(h, w) for b in cam["Image:buffer"]]
    outcome = ent.get(f"{prefix}/outcome", {}).get("TextLog:text", [["?"]])[0][0]
    actor = ent.get(f"{prefix}/actor", {}).get("TextLog:text", [["?"]])[0][0]

    fig = plt.figure(figsize=(12, 7))
    grid = fig.add_gridspec(3, 4)
    for j, k in enumerate(np.linspace(0, len(frames) - 1, 4).astype(int)):
        ax = fig.add_subplot(grid[0, j])
        ax.imshow(frames[k], cmap="gray", vmin=0, vmax=255)
        ax.set_title(f"camera, step {steps[k]}", fontsize=9)
        ax.axis("off")
    for j, axes in enumerate((("Fx", "Fy"), ("Fz",), ("Tx", "Ty", "Tz"))):
        ax = fig.add_subplot(grid[1, j])
        for a in axes:
            for kind, style in (("measured", "-"), ("target", "--")):
                name = f"{prefix}/wrench/{a}/{kind}"
                if name in ent:
                    ax.plot(*series(ent, name), style, label=f"{a} {kind}")
        ax.set_title("wrench " + "/".join(axes) + (" (N)" if axes[0][0] == "F" else " (N·m)"), fontsize=9)
        ax.legend(fontsize=7)
    ax = fig.add_subplot(grid[1, 3])
    if f"{prefix}/depth_mm" in ent:
        ax.plot(*series(ent, f"{prefix}/depth_mm"))
    ax.set_title("insertion depth (mm)", fontsize=9)
    ax = fig.add_subplot(grid[2, :2])
    for n in ("dx_mm", "dy_mm", "dz_mm"):
        if f"{prefix}/tcp_pose/{n}" in ent:
            ax.plot(*series(ent, f"{prefix}/tcp_pose/{n}"), label=n)
    ax.set_title("TCP pose (mm)", fontsize=9)
    ax.legend(fontsize=7)
    ax.set_xlabel("step")
    ax = fig.add_subplot(grid[2, 2:])
    ax.axis("off")
    ax.text(0, 0.6, f"{prefix}\nactor: {actor}\noutcome: {outcome}", fontsize=11, family="monospace")
    fig.suptitle(f"{args.rrd}: entities read back with rerun.chunk.RrdReader", fontsize=10)
    fig.tight_layout()
    fig.savefig(args.png, dpi=90)
    print(f"wrote {args.png} ({prefix}, {len(frames)} steps, {outcome})")


if __name__ == "__main__":
    main()
