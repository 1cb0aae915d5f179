"""The provenance notes of a study page: a line where its cells came from a demonstrator, an
image pipeline or numerics other than today's, so that stale or mixed results are never read as
current ones. ``report.write_report`` puts them in each page's header.
"""

from __future__ import annotations

from collections import Counter
from collections.abc import Mapping
from typing import Any


def demonstrator_note(manifest: Mapping[str, Any], results: Mapping[str, Any]) -> str:
    """A line when a study's cells came from a demonstrator other than their profile's default ('' when
    not), so that results of two demonstrators are never read as one. The default depends on the
    cell's profile (``human-like-2`` when the operator factor is on)."""
    from connector_bc.demos.demonstrators import default_demonstrator
    from connector_bc.experiments.cells import cell_demonstrator
    from connector_bc.sim.realism import resolve_realism

    done = [results[e["key"]] for e in manifest["entries"] if e["key"] in results]
    versions = Counter((cell_demonstrator(r), default_demonstrator(resolve_realism(r["config"]["data"].get("realism"))))
                       for r in done)
    odd = {pair: n for pair, n in versions.items() if pair[0] != pair[1]}
    if not odd:
        return ""
    parts = [f"{n} of {len(done)} cells came from datasets of demonstrator {v}, not their profile's default {d}"
             for (v, d), n in odd.items()]
    return "; ".join(parts) + " (demos/demonstrators.py)."


def images_note(manifest: Mapping[str, Any], results: Mapping[str, Any]) -> str:
    """A line when cells were rendered with an older image pipeline than today's for their profile
    ('' when not): format 1 had the grey-level bug, format 2 an aliased ideal camera
    (sim/webcam.IMAGE_FORMAT), so those results are stale."""
    from connector_bc.experiments.cells import cell_images
    from connector_bc.sim.realism import resolve_realism
    from connector_bc.sim.webcam import image_format

    def stale(result: Mapping[str, Any]) -> int | None:
        profile = resolve_realism(result["config"]["data"].get("realism", "ideal"))
        found = cell_images(result)
        return found if found < image_format(profile.camera.enabled) else None

    done = [results[e["key"]] for e in manifest["entries"] if e["key"] in results]
    old = [f for f in (stale(r) for r in done) if f is not None]
    if not old:
        return ""
    why = {1: "format 1, whose grey conversion wrapped around in uint8 (contrast squeezed 3.4x; fixed after commit 7586d7f)",
           2: "format 2, whose ideal camera rendered aliased edges that hide a degree of yaw (fixed after commit de75930)"}
    parts = [f"{old.count(f)} with {why.get(f, f'format {f}')}" for f in sorted(set(old))]
    return (f"{len(old)} of {len(done)} cells were rendered with an older image pipeline than today's for their "
            f"profile (sim/webcam.py): {'; '.join(parts)}. Stale, kept for the record.")


def numerics_note(manifest: Mapping[str, Any], results: Mapping[str, Any]) -> str:
    """A line when cells were trained under numerics other than today's ('' when not): their keys
    stand for other arithmetic (connector_bc/numerics.py), so their numbers may not come back."""
    from connector_bc.numerics import NUMERICS_VERSION, numerics_of

    done = [results[e["key"]] for e in manifest["entries"] if e["key"] in results and results[e["key"]]["kind"] == "bc"]
    versions = Counter(numerics_of(r) for r in done)
    old = {v: n for v, n in versions.items() if v != NUMERICS_VERSION}
    if not old:
        return ""
    parts = ", ".join(f"{n} under numerics {v}" for v, n in sorted(old.items()))
    return (f"{sum(old.values())} of {len(done)} trained cells ran under other numerics than today's "
            f"{NUMERICS_VERSION} ({parts}; connector_bc/numerics.py): a rerun may not give their numbers.")
