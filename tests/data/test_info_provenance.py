"""`dataset info` names the realism profile a store was collected under, with its values' hash, and
its demonstrator; a store from before they were recorded says so (issue 39)."""

from __future__ import annotations

import json

from connector_bc.cli import main
from connector_bc.data.info import summarize_store
from connector_bc.data.synthetic import write_synthetic_store
from connector_bc.sim.realism import realism_attrs, resolve_realism


def _lines(capsys) -> dict[str, str]:
    out = capsys.readouterr().out
    return {line[:16].strip(): line[16:].strip() for line in out.splitlines() if line[:1] != " "}


def test_info_names_the_realism_profile_with_its_hash_and_the_demonstrator(tmp_path, capsys):
    profile = resolve_realism("hardware:camera=off")
    attrs = {"connector": "synthetic", "setup": "none", "demonstrator": "human-like-2", **realism_attrs(profile)}
    store = write_synthetic_store(tmp_path / "s.zarr", n_train=1, n_val=1, image_size=8, attrs=attrs)
    summary = summarize_store(store.path)
    assert summary["realism"] == {"spec": "hardware:camera=off", "values_id": profile.values_id}
    assert summary["demonstrator"] == "human-like-2"

    assert main(["dataset", "info", str(store.path)]) == 0
    lines = _lines(capsys)
    assert lines["realism"] == f"hardware:camera=off  (values {profile.values_id.partition('@')[2]})"
    assert lines["demonstrator"] == "human-like-2"
    assert main(["dataset", "info", str(store.path), "--json"]) == 0
    assert json.loads(capsys.readouterr().out)["realism"]["values_id"] == profile.values_id


def test_a_store_from_before_the_attrs_says_not_recorded(tmp_path, capsys):
    store = write_synthetic_store(tmp_path / "old.zarr", n_train=1, n_val=1, image_size=8)
    summary = summarize_store(store.path)
    assert summary["realism"] is None and summary["demonstrator"] is None
    assert main(["dataset", "info", str(store.path)]) == 0
    lines = _lines(capsys)
    assert lines["realism"] == "unknown (not recorded)"
    assert lines["demonstrator"] == "unknown (not recorded)"
