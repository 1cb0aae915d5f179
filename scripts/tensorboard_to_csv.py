"""Copy the TensorBoard scalars of a run (e.g. a residual's train/tensorboard) into one CSV of (step, tag, value),
so that docs/results keeps the PPO diagnostics without the event files.

Usage: .venv/bin/python scripts/tensorboard_to_csv.py TENSORBOARD_DIR OUT.csv
"""
import csv
import glob
import sys

from tensorboard.backend.event_processing.event_accumulator import EventAccumulator

src, dest = sys.argv[1], sys.argv[2]
with open(dest, "w", newline="") as f:
    w = csv.writer(f)
    w.writerow(["step", "tag", "value"])
    for path in sorted(glob.glob(f"{src}/**/events*", recursive=True)):
        ea = EventAccumulator(path)
        ea.Reload()
        for tag in ea.Tags()["scalars"]:
            for e in ea.Scalars(tag):
                w.writerow([e.step, tag, f"{e.value:.6g}"])
