"""The clinical entry through the REST API: stored with its derived poses, planned, 422s."""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

from api_support import ROOT, Recorder
from fastapi.testclient import TestClient

API = "/api/v1"
EXAMPLE = ROOT / "examples" / "clinical_case.json"


def _example() -> dict[str, Any]:
    data: dict[str, Any] = json.loads(Path(EXAMPLE).read_text())
    return data


def test_a_clinical_case_is_stored_with_its_entry_and_derived_poses(
    api: tuple[TestClient, Recorder],
) -> None:
    client, jobs = api
    r = client.post(f"{API}/cases", json=_example())
    assert r.status_code == 201, r.text
    stored = r.json()["case"]
    assert stored["clinical"]["deformity"]["axial_rotation"] == {"deg": 8.0, "label": "external"}
    assert len(stored["start"]["position_mm"]) == 3 and stored["goal"]["position_mm"][2] > 590
    case_id = r.json()["id"]
    # a stored case is a valid body as it stands (PUT it back: same poses)
    again = client.put(f"{API}/cases/{case_id}", json=stored)
    assert again.status_code == 200, again.text
    assert again.json()["case"]["start"] == stored["start"]
    # planned as a job, the plan carries the clinical blocks
    plan_id = client.post(f"{API}/cases/{case_id}/plans", json={"seed": 0, "schedule": "robot"})
    assert plan_id.status_code == 202
    assert jobs.run() == ["done"]
    plan = client.get(f"{API}/plans/{plan_id.json()['id']}").json()
    assert plan["ok"] is True
    assert plan["clinical"]["start_from"] == "struts"
    assert plan["clinical"]["mounting_check"]["within_tolerance"] is True
    assert plan["deformity_track"]["kind"] == "robot"
    assert plan["deformity_track"]["axial_rotation_deg"][0] == -8.0
    # a re-smoothing at another speed gets its own track (not the parent's)
    r = client.post(
        f"{API}/plans/{plan['id']}/smoothing", json={"schedule": "robot", "v_max_mm_s": 1.0}
    )
    assert r.status_code == 202, r.text
    assert jobs.run() == ["done"]
    derived = client.get(f"{API}/plans/{r.json()['id']}").json()
    track, parent = derived["deformity_track"], plan["deformity_track"]
    assert track["kind"] == "robot" and len(track["t_s"]) > len(parent["t_s"])
    assert len(track["t_s"]) == derived["schedule"]["n_samples"]


def test_impossible_clinical_entries_are_422_with_field_value_and_limit(
    api: tuple[TestClient, Recorder],
) -> None:
    client, _ = api
    body = _example()
    body["clinical"]["frame"]["distal_ring_diameter_mm"] = -300
    body["clinical"]["deformity"]["ap_angulation"] = {"deg": 90, "label": "varus"}
    r = client.post(f"{API}/cases", json=body)
    assert r.status_code == 422
    found = {p["field"]: p for p in r.json()["problems"]}
    assert found["clinical.frame.distal_ring_diameter_mm"]["value"] == -300
    assert found["clinical.frame.distal_ring_diameter_mm"]["limit"] == 0.01
    assert found["clinical.deformity.ap_angulation.deg"]["limit"] == 90.0
