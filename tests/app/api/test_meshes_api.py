"""Meshes over REST: upload (STL binary/ASCII, PLY, OBJ), refusals, a case that plans with one."""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import trimesh
from api_support import Recorder
from fastapi.testclient import TestClient
from sqlalchemy import func, select

from app.models import Mesh

API = "/api/v1"
ROOT = Path(__file__).resolve().parents[3]
EXAMPLE = ROOT / "examples" / "mesh_fragment"
CYL = trimesh.creation.cylinder(radius=5.0, height=10.0, sections=48)
CYL.apply_translation([0.0, 0.0, -5.0])


def _upload(client: TestClient, data: bytes, filename: str, name: str | None = None) -> Any:
    form = {"name": name} if name else None
    return client.post(f"{API}/meshes", files={"file": (filename, data)}, data=form)


def _stored(client: TestClient) -> int:
    with client.app.state.sessions() as s:  # type: ignore[attr-defined]
        return int(s.scalar(select(func.count()).select_from(Mesh)) or 0)


def test_upload_every_format_read_metadata_and_bytes(api: tuple[TestClient, Recorder]) -> None:
    client, _ = api
    for filename, kind in (
        ("frag.stl", "stl"),
        ("frag_ascii.stl", "stl_ascii"),
        ("frag.ply", "ply"),
        ("frag.obj", "obj"),
    ):
        exported = CYL.export(file_type=kind)
        raw = exported.encode() if isinstance(exported, str) else exported
        r = _upload(client, raw, filename, name=f"fragment {kind}")
        assert r.status_code == 201, r.text
        body = r.json()
        assert body["name"] == f"fragment {kind}" and body["watertight"] is True
        assert body["triangles"] == len(CYL.faces)
        assert abs(body["volume_mm3"] - CYL.volume) < 1e-3 * CYL.volume
        low, high = body["bounds_mm"]
        assert abs(low[2] + 10.0) < 1e-4 and abs(high[2]) < 1e-4 and abs(high[0] - 5.0) < 1e-4
        meta = client.get(f"{API}/meshes/{body['id']}").json()
        assert meta["id"] == body["id"] and meta["triangles"] == body["triangles"]
        file = client.get(f"{API}/meshes/{body['id']}/file")
        assert file.status_code == 200 and file.content == raw
    assert client.get(f"{API}/meshes/nope").status_code == 404


def test_broken_open_huge_and_unknown_meshes_are_422_and_store_nothing(
    api: tuple[TestClient, Recorder],
) -> None:
    client, _ = api
    holed = CYL.copy()
    holed.update_faces([i > 0 for i in range(len(CYL.faces))])
    cases = [
        (b"solid broken\nfacet nonsense\n", "x.stl", "file"),
        (CYL.export(file_type="stl"), "x.3mf", "file"),
        (holed.export(file_type="stl"), "open.stl", "file"),
        (b"\0" * (10_000_001), "huge.stl", "file"),
    ]
    for data, filename, field in cases:
        r = _upload(client, data, filename)
        assert r.status_code == 422, (filename, r.text)
        problems = r.json()["problems"]
        assert problems and problems[0]["field"] == field and problems[0]["message"]
    huge = _upload(client, b"\0" * 10_000_001, "huge.stl").json()["problems"][0]
    assert huge["value"] == 10_000_001 and huge["limit"] == 10_000_000
    assert "watertight" in _upload(client, holed.export(file_type="stl"), "o.stl").text
    assert _stored(client) == 0


def _mesh_case(mesh_id: str) -> dict[str, Any]:
    case: dict[str, Any] = json.loads((EXAMPLE / "paper_mesh_fragment.json").read_text())
    case["fragment"] = {"radius_mm": 5.0, "length_mm": 10.0, "mesh_id": mesh_id}
    return case


def test_a_case_with_a_mesh_fragment_plans_and_certifies(
    api: tuple[TestClient, Recorder],
) -> None:
    client, jobs = api
    mesh = _upload(client, (EXAMPLE / "fragment_small.stl").read_bytes(), "f.stl").json()
    r = client.post(f"{API}/cases", json=_mesh_case(mesh["id"]))
    assert r.status_code == 201, r.text
    assert r.json()["warnings"] == [] and r.json()["case"]["fragment"]["mesh_id"] == mesh["id"]
    case_id = r.json()["id"]
    r = client.post(f"{API}/cases/{case_id}/plans", json={"seed": 0, "schedule": "robot"})
    assert r.status_code == 202, r.text
    assert jobs.run() == ["done"]
    plan = client.get(f"{API}/plans/{r.json()['id']}").json()
    assert plan["status"] == "exact" and plan["certificate"]["passed"] is True, plan.get("error")
    conditions = {c["name"]: c for c in plan["certificate"]["conditions"]}
    assert conditions["obstacle_clearance"]["worst_margin"] >= 0.0


def test_mesh_references_that_cannot_be_resolved_are_422(
    api: tuple[TestClient, Recorder],
) -> None:
    client, _ = api
    r = client.post(f"{API}/cases", json=_mesh_case("0123456789abcdef"))
    assert r.status_code == 422
    problem = r.json()["problems"][0]
    assert problem["field"] == "fragment.mesh_id" and problem["value"] == "0123456789abcdef"
    case = _mesh_case("x")
    case["fragment"] = {"radius_mm": 5.0, "length_mm": 10.0, "mesh_file": "fragment_small.stl"}
    r = client.post(f"{API}/cases", json=case)
    assert r.status_code == 422 and r.json()["problems"][0]["field"] == "fragment.mesh_file"


def test_a_far_mesh_is_flagged_in_the_response(api: tuple[TestClient, Recorder]) -> None:
    client, _ = api
    far = CYL.copy()
    far.apply_translation([0.0, 0.0, -150.0])  # 150 mm below the reference point
    mesh = _upload(client, far.export(file_type="stl"), "far.stl").json()
    r = client.post(f"{API}/cases", json=_mesh_case(mesh["id"]))
    assert r.status_code == 201, r.text
    (warning,) = r.json()["warnings"]
    assert "155.0 mm" in warning and "100 mm" in warning


def test_the_3d_scene_draws_an_uploaded_mesh_from_the_database(
    api: tuple[TestClient, Recorder],
) -> None:
    from app.services.meshes import scene_mesh_loader

    client, _ = api
    r = _upload(client, CYL.export(file_type="stl"), "frag.stl")
    assert r.status_code == 201, r.text
    load = scene_mesh_loader(client.app.state.sessions)  # type: ignore[attr-defined]
    mesh = load({"radius_mm": 5.0, "mesh_id": r.json()["id"]})
    assert mesh is not None and len(mesh.faces) == len(CYL.faces)
    assert abs(float(mesh.bounds[0][2]) + 10.0) < 1e-4  # mm, the part's own frame, unmoved
    assert load({"radius_mm": 5.0}) is None  # no mesh: the cylinder is drawn
    assert load({"mesh_id": "gone"}) is None
