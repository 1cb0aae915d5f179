"""The summary that ``connector-bc dataset info`` prints."""

from __future__ import annotations

from collections import Counter
from pathlib import Path
from typing import Any

import numpy as np

from connector_bc.data.store import DemoStore


def step_statistics(lengths: np.ndarray) -> dict[str, float]:
    """mean / median / min / max / p10 / p90 / p95 of episode lengths (steps); {} when empty."""
    lengths = np.asarray(lengths, dtype=np.float64)
    if lengths.size == 0:
        return {}
    p10, p90, p95 = np.percentile(lengths, [10, 90, 95])
    return {
        "mean": float(lengths.mean()),
        "median": float(np.median(lengths)),
        "min": float(lengths.min()),
        "max": float(lengths.max()),
        "p10": float(p10),
        "p90": float(p90),
        "p95": float(p95),
    }


def actor_steps(store: DemoStore) -> dict[str, int]:
    """Steps per actor (``schema.ACTORS``), over all committed episodes and over the intervention
    episodes alone (the operator's effort in ``connector-bc improve``)."""
    from connector_bc.data import schema

    actors = store.actors()
    sources = store.episodes_table()["source"].astype(str)
    in_intervention = np.repeat(sources == "intervention", store.episode_lengths)
    out = {name: int(np.sum(actors == code)) for code, name in enumerate(schema.ACTORS)}
    out.update({f"intervention_{name}": int(np.sum((actors == code) & in_intervention))
                for code, name in enumerate(schema.ACTORS)})
    return out


def realism_summary(attrs: dict[str, Any]) -> dict[str, Any] | None:
    """The realism profile a store was collected under, as ``collect`` recorded it: its spec and
    its values' id (``name@hash``, sim/realism.py), which tells two profiles of one name apart
    after a recalibration. None for a store from before profiles were recorded."""
    from connector_bc.sim.realism import realism_from_attrs

    if "realism" not in attrs and "realism_profile" not in attrs:
        return None
    try:
        values_id = realism_from_attrs(attrs).values_id
    except (KeyError, TypeError, ValueError):  # values of another version of the profile: still show the spec
        values_id = None
    spec = attrs.get("realism") or dict(attrs.get("realism_profile") or {}).get("spec")  # the full values hold it too
    return {"spec": spec, "values_id": values_id}


def summarize_store(path: str | Path) -> dict[str, Any]:
    """A JSON-serialisable summary of a store (committed episodes only)."""
    store = DemoStore.open(path, mode="r")
    table = store.episodes_table()
    failed = store.failed_table()
    lengths = store.episode_lengths
    splits = table["split"].astype(str)
    poses = store.start_poses()
    attrs = store.attrs
    return {
        "path": str(store.path),
        "format_version": attrs.get("format_version"),
        "realism": realism_summary(attrs),
        "demonstrator": attrs.get("demonstrator"),
        "episodes": store.n_episodes,
        "steps": store.n_steps,
        "image_size": list(store.image_size),
        "step_stats": step_statistics(lengths),
        "step_stats_by_split": {s: step_statistics(lengths[splits == s]) for s in sorted(set(splits))},
        "connectors": dict(Counter(table["connector"].astype(str).tolist())),
        "setups": dict(Counter(table["setup"].astype(str).tolist())),
        "sources": dict(Counter(table["source"].astype(str).tolist())),
        "interventions": int(np.sum(table["source"].astype(str) == "intervention")),
        "actor_steps": actor_steps(store),
        "splits": dict(Counter(splits.tolist())),
        "failed_attempts": len(failed["attempt"]),
        "failure_modes": dict(Counter(failed["failure"].astype(str).tolist())),
        "planned_poses": {name: len(value) for name, value in poses.items()},
        "planner": store.planner_config(),
    }
