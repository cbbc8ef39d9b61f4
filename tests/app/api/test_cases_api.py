"""Cases over the API: versions, validation (422 naming field, value, limit), nothing stored."""

from __future__ import annotations

import copy
import json
from pathlib import Path
from typing import Any

import pytest
from api_support import TOKEN, Recorder, make_client
from fastapi.testclient import TestClient
from pydantic import ValidationError

from app.config import Settings

API = "/api/v1"


def count(client: TestClient) -> int:
    n: int = client.get(f"{API}/cases").json()["count"]
    return n


def test_case_lifecycle_keeps_every_version(
    api: tuple[TestClient, Recorder], paper: dict[str, Any]
) -> None:
    client, _ = api
    r = client.post(f"{API}/cases", json=paper)
    assert r.status_code == 201
    body = r.json()
    case_id = body["id"]
    assert body["version"] == 1 and body["case"]["start"] == paper["start"]
    edited = copy.deepcopy(paper)
    edited["goal"]["position_mm"] = [1.0, 0.0, 600.0]
    r = client.put(f"{API}/cases/{case_id}", json=edited)
    assert r.status_code == 200 and r.json()["version"] == 2
    assert client.get(f"{API}/cases/{case_id}").json()["case"]["goal"]["position_mm"][0] == 1.0
    v1 = client.get(f"{API}/cases/{case_id}", params={"version": 1}).json()
    assert v1["case"]["goal"]["position_mm"] == [0.0, 0.0, 600.0]
    listing = client.get(f"{API}/cases").json()
    assert listing["count"] == 1 and listing["items"][0]["version"] == 2
    assert client.delete(f"{API}/cases/{case_id}").status_code == 204
    assert client.get(f"{API}/cases/{case_id}").status_code == 404
    assert count(client) == 0


def test_cases_paginate(api: tuple[TestClient, Recorder], paper: dict[str, Any]) -> None:
    client, _ = api
    ids = [client.post(f"{API}/cases", json=paper).json()["id"] for _ in range(3)]
    page = client.get(f"{API}/cases", params={"offset": 1, "limit": 1}).json()
    assert page["count"] == 3 and [c["id"] for c in page["items"]] == ids[1:2]


def test_rod_past_800_mm_is_422_naming_rod_length_and_limit(
    api: tuple[TestClient, Recorder], paper: dict[str, Any]
) -> None:
    client, _ = api
    bad = copy.deepcopy(paper)
    bad["start"]["position_mm"] = [10.0, 10.0, 760.0]
    bad["workspace"]["high_mm"] = [45.0, 45.0, 800.0]
    r = client.post(f"{API}/cases", json=bad)
    assert r.status_code == 422
    rods = [p for p in r.json()["problems"] if ".rod_lengths[" in p["field"]]
    assert rods, r.json()
    p = rods[0]
    assert p["field"].startswith("start.rod_lengths[")
    assert p["value"] > 800.0 and p["limit"] == 800.0
    assert "rod" in p["message"] and "800" in p["message"]
    assert count(client) == 0


@pytest.mark.parametrize(
    "text",
    [
        '{"start": {"position_mm": [NaN, 0, 560], "euler_deg": [0, 0, 0]}}',
        '{"start": {"position_mm": [Infinity, 0, 560], "euler_deg": [0, 0, 0]}}',
        '{"start": {"position_mm": [1e999, 0, 560], "euler_deg": [0, 0, 0]}}',
        '{"goal_tolerance_mm": 1e308}',
        '{"obstacles": [{"center_mm": [0, 0, 0], "radius_mm": 1e30}]}',
        '{"name": "' + "x" * 5000 + '"}',
        '{"start": {"position_mm": [10, 10, 560], "euler_deg": [12, 15, 10], "x": 1}}',
        '{"goal_tolerance_mm": "1"}',
        '{"goal_tolerance_mm": true}',
        "[" * 5000 + "]" * 5000,
        "not json",
    ],
)
def test_untrusted_case_bodies_are_422_and_store_nothing(
    api: tuple[TestClient, Recorder], paper: dict[str, Any], text: str
) -> None:
    client, _ = api
    if text.startswith("{"):  # patch the paper case with the fragment
        merged = json.dumps(paper)[:-1] + ", " + text[1:]
        body = merged if '"x": 1' not in text else text
    else:
        body = text
    r = client.post(f"{API}/cases", content=body, headers={"Content-Type": "application/json"})
    assert r.status_code == 422, r.text
    assert r.json()["problems"], r.json()
    assert count(client) == 0


def test_obstacle_count_and_body_size_are_limited(tmp_path: Path, paper: dict[str, Any]) -> None:
    client, _ = make_client(tmp_path, max_obstacles=2, max_body_bytes=20_000)
    with client:
        many = copy.deepcopy(paper)
        many["obstacles"] = [
            {"center_mm": [-30.0, -30.0, 545.0 + k], "radius_mm": 0.1} for k in range(3)
        ]
        r = client.post(f"{API}/cases", json=many)
        assert r.status_code == 422
        assert r.json()["problems"][0] == {
            "field": "obstacles",
            "message": "3 obstacles exceed this server's limit of 2",
            "value": 3,
            "limit": 2,
        }
        huge = copy.deepcopy(paper)
        huge["description"] = "y" * 50_000
        assert client.post(f"{API}/cases", json=huge).status_code == 413
        chunks = (b"x" * 10_000 for _ in range(5))  # streamed, no Content-Length
        r = client.post(f"{API}/cases", content=chunks)
        assert r.status_code == 413
        assert count(client) == 0


def test_bearer_tokens_guard_the_api_not_health(tmp_path: Path, paper: dict[str, Any]) -> None:
    client, _ = make_client(tmp_path, api_tokens=TOKEN)
    with client:
        assert client.get(f"{API}/health").status_code == 200
        assert client.get("/health").status_code == 200
        r = client.get(f"{API}/cases")
        assert r.status_code == 401 and r.headers["www-authenticate"] == "Bearer"
        wrong = {"Authorization": "Bearer " + TOKEN[:-1] + "X"}
        assert client.get(f"{API}/cases", headers=wrong).status_code == 401
        good = {"Authorization": f"Bearer {TOKEN}"}
        assert client.post(f"{API}/cases", json=paper, headers=good).status_code == 201


def test_settings_refuse_a_public_host_without_token() -> None:
    with pytest.raises(ValidationError, match="not a loopback address and no API token"):
        Settings(host="0.0.0.0")
    assert Settings(host="0.0.0.0", api_tokens=TOKEN).host == "0.0.0.0"
    assert Settings(host="::1").host == "::1"
    with pytest.raises(ValidationError, match="at least 16 characters"):
        Settings(api_tokens="short")


def test_cors_is_closed_by_default(api: tuple[TestClient, Recorder]) -> None:
    client, _ = api
    r = client.options(
        f"{API}/cases",
        headers={"Origin": "https://evil.example", "Access-Control-Request-Method": "GET"},
    )
    assert "access-control-allow-origin" not in r.headers


def test_health_and_ready(api: tuple[TestClient, Recorder]) -> None:
    client, _ = api
    assert client.get(f"{API}/health").json()["status"] == "ok"
    assert client.get(f"{API}/ready").json() == {"status": "ready", "database": "sqlite"}


def test_openapi_documents_the_paper_case(api: tuple[TestClient, Recorder]) -> None:
    client, _ = api
    spec = client.get("/openapi.json").json()
    post = spec["paths"]["/api/v1/cases"]["post"]
    example = post["requestBody"]["content"]["application/json"]["example"]
    assert example["start"]["euler_deg"] == [12.0, 15.0, 10.0]
    assert "CaseSpec" in spec["components"]["schemas"]
    assert {"201", "422", "413", "401"} <= set(post["responses"])
    # integer bounds stay exact integers (2**63 - 1 was printed as a float, 2**63)
    schemas = spec["components"]["schemas"]
    seed = schemas["PlanOptions"]["properties"]["seed"]
    assert seed["maximum"] == 2**63 - 1 and isinstance(seed["maximum"], int)
    assert schemas["BenchmarkRequest"]["properties"]["seed0"]["maximum"] == 2**62


def test_degenerate_robots_are_422_not_500(
    api: tuple[TestClient, Recorder], paper: dict[str, Any]
) -> None:
    """Found by schemathesis: radii and limits that underflow once converted."""
    client, _ = api
    for key in ("platform_radius_mm", "hinge_angle_max_deg"):
        bad = copy.deepcopy(paper)
        bad["robot"][key] = 5e-324
        r = client.post(f"{API}/cases", json=bad)
        assert r.status_code == 422, (key, r.text)
        r = client.post(
            f"{API}/kinematics/inverse", json={"robot": bad["robot"], "poses": [paper["start"]]}
        )
        assert r.status_code == 422, (key, r.text)
    assert count(client) == 0
