"""Integrity check of a demonstration store: every problem, each naming the array/field and value.

An uncommitted tail (data or metadata beyond the last commit, left by a killed writer) is not a
problem: it is reported as a note, because readers ignore it and the next writer truncates it.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import zarr

from connector_bc.data import schema
from connector_bc.data.store import read_column


@dataclass
class Report:
    """The result of :func:`validate_store`: ``problems`` make the store invalid, ``notes`` do not."""

    path: Path
    problems: list[str] = field(default_factory=list)
    notes: list[str] = field(default_factory=list)

    @property
    def ok(self) -> bool:
        return not self.problems


def _dtype_matches(arr: zarr.Array, col: schema.Column) -> bool:
    if col.dtype == "str":
        return arr.dtype.kind in ("T", "U", "O")
    return np.dtype(arr.dtype) == np.dtype(col.dtype)


def _check_column(report: Report, arr: zarr.Array, name: str, col: schema.Column, trailing) -> bool:
    ok = True
    if not _dtype_matches(arr, col):
        report.problems.append(f"{name}: dtype is {arr.dtype}, expected {col.dtype}")
        ok = False
    if tuple(arr.shape[1:]) != tuple(trailing):
        report.problems.append(
            f"{name}: shape is {tuple(arr.shape)}, expected (n, {', '.join(map(str, trailing))})".replace(", )", ")")
        )
        ok = False
    return ok


def _check_table(report: Report, group, prefix: str, fields, n_rows: int | None) -> int | None:
    """Checks one metadata table; returns its committed row count (n_rows, or the commit column's)."""
    if group is None:
        report.problems.append(f"{prefix}: missing group")
        return n_rows
    arrays = {}
    for name, col in fields.items():
        if name not in group:
            report.problems.append(f"{prefix}/{name}: missing")
            continue
        arrays[name] = group[name]
        _check_column(report, group[name], f"{prefix}/{name}", col, col.trailing)
    if n_rows is None:  # the failed-attempts table commits with its last column
        commit = list(fields)[-1]
        if commit not in arrays:
            return None
        n_rows = arrays[commit].shape[0]
    for name, arr in arrays.items():
        if arr.shape[0] < n_rows:
            report.problems.append(f"{prefix}/{name}: {arr.shape[0]} rows, expected {n_rows} (metadata length mismatch)")
        elif arr.shape[0] > n_rows:
            report.notes.append(f"{prefix}/{name}: {arr.shape[0] - n_rows} uncommitted row(s) beyond {n_rows} (ignored)")
    return n_rows


def validate_store(path: str | Path, deep: bool = False) -> Report:
    """Check a store without modifying it: the schema, every chunk's presence on disk, and with
    ``deep`` every chunk decoded and every episode's checksum (data/integrity.py)."""
    path = Path(path)
    report = Report(path)
    try:
        _validate(path, report, deep)
    except Exception as exc:  # noqa: BLE001 - a damaged chunk of the metadata: one line, never a traceback
        from connector_bc.data.integrity import first_line

        report.problems.append(f"{path}: unreadable ({first_line(exc)})")
    return report


def _validate(path: Path, report: Report, deep: bool) -> None:
    if not (path / "zarr.json").exists():
        report.problems.append(f"{path}: not a zarr store (no zarr.json)")
        return
    try:
        root = zarr.open_group(path, mode="r")
    except Exception as exc:  # a corrupted zarr.json, a v2 store, ...
        report.problems.append(f"{path}: cannot open as a zarr v3 group: {exc}")
        return

    attrs = dict(root.attrs)
    version = attrs.get("format_version")
    if attrs.get("format") != schema.FORMAT:
        report.problems.append(f"attrs.format: {attrs.get('format')!r}, expected {schema.FORMAT!r}")
    if not isinstance(version, int):
        report.problems.append(f"attrs.format_version: {version!r} is not an integer")
    elif version > schema.FORMAT_VERSION:
        report.problems.append(
            f"attrs.format_version: {version} is newer than this version supports ({schema.FORMAT_VERSION})"
        )
    elif version < schema.MIN_FORMAT_VERSION:
        report.problems.append(f"attrs.format_version: {version} is not a version of this format "
                               f"(versions {schema.MIN_FORMAT_VERSION}..{schema.FORMAT_VERSION})")
    elif version < 2:
        report.notes.append(f"format v{version}: no per-episode checksums (opening the store for appending "
                            "adds them)")
    image_size = attrs.get("image_size")
    if not (isinstance(image_size, list) and len(image_size) == 2 and all(isinstance(v, int) and v > 0 for v in image_size)):
        report.problems.append(f"attrs.image_size: {image_size!r}, expected [H, W] of positive integers")
        image_size = None

    # episode_ends
    ends = None
    try:
        ends_arr = root["meta/episode_ends"]
    except KeyError:
        report.problems.append("meta/episode_ends: missing")
    else:
        if np.dtype(ends_arr.dtype) != np.int64 or ends_arr.ndim != 1:
            report.problems.append(f"meta/episode_ends: dtype {ends_arr.dtype}, ndim {ends_arr.ndim}; expected 1-D int64")
        ends = np.asarray(ends_arr[:]).astype(np.int64).reshape(-1)
        if len(ends):
            if ends[0] <= 0:
                report.problems.append(f"meta/episode_ends[0] = {ends[0]}: the first episode is empty or negative")
            bad = np.flatnonzero(np.diff(ends) <= 0)
            for i in bad[:10]:
                report.problems.append(
                    f"meta/episode_ends not strictly increasing at index {i + 1}: {ends[i]} -> {ends[i + 1]}"
                )
            if len(bad) > 10:
                report.problems.append(f"meta/episode_ends: {len(bad) - 10} more non-increasing entries")
    n_steps = int(ends[-1]) if ends is not None and len(ends) else 0
    n_episodes = len(ends) if ends is not None else 0

    # every chunk of every committed row on disk (before any value is read: a missing chunk reads as zeros)
    from connector_bc.data.integrity import first_line, deep_check, fast_check

    missing: dict[str, str] = {}
    if ends is not None and all(g in root for g in ("meta/episodes", "meta/failed_attempts")):
        missing = fast_check(path, root, n_steps, n_episodes)
        if isinstance(version, int) and version < 2:
            # before format 2 zarr skipped writing all-zero chunks, so an absent chunk may be data
            if missing:
                report.notes.append(f"format v{version}: {len(missing)} array(s) have chunks absent on disk, which "
                                    "read as zeros (v1 did not write all-zero chunks; opening the store for "
                                    "appending writes them and adds checksums)")
            missing = {}
        report.problems += list(missing.values())

    # data/<key>
    for key, col in schema.STEP_KEYS.items():
        name = f"data/{key}"
        try:
            arr = root[name]
        except KeyError:
            report.problems.append(f"{name}: missing")
            continue
        trailing = tuple(image_size) if key == "image" and image_size else col.trailing
        if key == "image" and not image_size:
            trailing = tuple(arr.shape[1:])
        shape_ok = _check_column(report, arr, name, col, trailing)
        if arr.shape[0] < n_steps:
            report.problems.append(
                f"{name}: truncated, {arr.shape[0]} steps but meta/episode_ends[-1] = {n_steps}"
            )
        elif arr.shape[0] > n_steps:
            report.notes.append(f"{name}: {arr.shape[0] - n_steps} uncommitted step(s) beyond {n_steps} (ignored)")
        if shape_ok and name not in missing and key in ("wrench", "action", "time") and n_steps and arr.shape[0] >= n_steps:
            try:
                values = np.asarray(arr[:n_steps])
            except Exception as exc:  # noqa: BLE001 - a truncated or corrupted chunk
                report.problems.append(f"{name}: unreadable chunk ({first_line(exc)}); "
                                       "`dataset validate --deep` names the rows")
                continue
            nonfinite = int(np.size(values) - np.count_nonzero(np.isfinite(values)))
            if nonfinite:
                report.problems.append(f"{name}: {nonfinite} non-finite value(s)")
            if key == "action" and np.any(np.abs(values[np.isfinite(values)]) > 1.0 + 1e-6):
                report.problems.append(f"{name}: values outside [-1, 1] (max |a| = {np.nanmax(np.abs(values)):.3g})")

    # data/actor (format >= 3): who acted at each step
    if isinstance(version, int) and version >= 3:
        name = f"data/{schema.ACTOR_COLUMN}"
        if name not in root:
            report.problems.append(f"{name}: missing (format v{version} has a per-step actor column)")
        else:
            arr = root[name]
            if _check_column(report, arr, name, schema.ACTOR, ()) and name not in missing:
                if arr.shape[0] < n_steps:
                    report.problems.append(f"{name}: truncated, {arr.shape[0]} steps but meta/episode_ends[-1] = "
                                           f"{n_steps}")
                elif n_steps:
                    values = np.asarray(arr[:n_steps])
                    bad = np.flatnonzero(values >= len(schema.ACTORS))
                    if len(bad):
                        report.problems.append(f"{name}[{bad[0]}] = {values[bad[0]]}: not an actor code (0..."
                                               f"{len(schema.ACTORS) - 1}: {', '.join(schema.ACTORS)})")
    elif isinstance(version, int) and version >= schema.MIN_FORMAT_VERSION:
        report.notes.append(f"format v{version}: no per-step actor column; every step reads as the operator's "
                            "(a run log's as the policy's); opening the store for appending adds it")

    # meta/episodes/*
    meta = root.get("meta")
    episodes = meta.get("episodes") if meta is not None else None
    fields = schema.episode_fields(version if isinstance(version, int) else schema.FORMAT_VERSION)
    _check_table(report, episodes, "meta/episodes", fields, n_episodes)
    if episodes is not None and ends is not None and "steps" in episodes and episodes["steps"].shape[0] >= n_episodes:
        steps = np.asarray(episodes["steps"][:n_episodes])
        lengths = np.diff(ends, prepend=0)
        for i in np.flatnonzero(steps != lengths)[:10]:
            report.problems.append(f"meta/episodes/steps[{i}] = {steps[i]}, but episode_ends give {lengths[i]}")
    for name, allowed in (("split", schema.SPLITS), ("source", schema.SOURCES)):
        if episodes is not None and name in episodes and episodes[name].shape[0] >= n_episodes:
            values = read_column(episodes[name], n_episodes)
            for value in sorted(set(values) - set(allowed)):
                report.problems.append(f"meta/episodes/{name}: unknown value {value!r} (allowed: {', '.join(allowed)})")
    if episodes is not None and "success" in episodes and episodes["success"].shape[0] >= n_episodes:
        failed = ~np.asarray(episodes["success"][:n_episodes]).astype(bool)
        if "source" in episodes and episodes["source"].shape[0] >= n_episodes:  # the policy's own rollouts are
            failed &= read_column(episodes["source"], n_episodes).astype(str) != "policy"  # never action labels
        failed = np.flatnonzero(failed)
        if len(failed):
            report.problems.append(f"meta/episodes/success: episodes {failed[:10].tolist()} are failures in the training data")

    _check_table(report, meta.get("failed_attempts") if meta is not None else None,
                 "meta/failed_attempts", schema.FAILED_FIELDS, None)

    poses = meta.get("start_poses") if meta is not None else None
    if poses is None:
        report.problems.append("meta/start_poses: missing (the planned train/val/test poses)")
    else:
        for name in schema.POSE_SETS:
            if name not in poses:
                report.problems.append(f"meta/start_poses/{name}: missing")
            elif poses[name].ndim != 2 or poses[name].shape[1] != 4:
                report.problems.append(f"meta/start_poses/{name}: shape {tuple(poses[name].shape)}, expected (n, 4)")
    if deep and not missing and ends is not None and episodes is not None:
        checksums = None
        if "checksum" in episodes and episodes["checksum"].shape[0] >= n_episodes:
            checksums = read_column(episodes["checksum"], n_episodes)
        actor_sums = None
        if "actor_checksum" in episodes and episodes["actor_checksum"].shape[0] >= n_episodes:
            actor_sums = read_column(episodes["actor_checksum"], n_episodes)
        report.problems += deep_check(root, ends, checksums, actor_sums)
        if checksums is None:
            report.notes.append("deep: chunks decoded; no checksums to compare (format v1)")
