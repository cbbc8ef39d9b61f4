"""Defects found using the API as a hospital integrator would (each with its fix's test)."""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import pytest
from api_support import Recorder, make_client
from fastapi.testclient import TestClient

from app.cli import main
from app.jobs import execute

TIMINGS = {"time_s", "plan_time_s", "postprocess_time_s", "wall_time_s"}

API = "/api/v1"
START = {"position_mm": [10.0, 10.0, 560.0], "euler_deg": [12.0, 15.0, 10.0]}


def without_timings(x: Any) -> Any:
    if isinstance(x, dict):
        return {k: without_timings(v) for k, v in x.items() if k not in TIMINGS}
    if isinstance(x, list):
        return [without_timings(v) for v in x]
    return x


def _case(client: TestClient, paper: dict[str, Any]) -> str:
    r = client.post(f"{API}/cases", json=paper)
    assert r.status_code == 201, r.text
    case_id: str = r.json()["id"]
    return case_id


def test_plan_requests_are_checked_with_the_cli_size_checks(
    api: tuple[TestClient, Recorder], paper: dict[str, Any]
) -> None:
    """POST /plans uses PlanOptions.size_problems: the CLI's exit-2 cases are the API's 422."""
    client, jobs = api
    case_id = _case(client, paper)
    # the paper's start has condition number ~3.7: with a limit of 2 nothing can be certified
    r = client.post(
        f"{API}/cases/{case_id}/plans", json={"schedule": "robot", "condition_number_max": 2.0}
    )
    assert r.status_code == 422, r.text
    body = r.json()
    assert body["error"] == "invalid request"
    problems = body["problems"]
    assert {p["field"] for p in problems} == {"condition_number_max"}
    assert all(p["value"] == 2.0 and p["limit"] > 2.0 for p in problems)
    assert any("start pose" in p["message"] and 3.0 < p["limit"] < 4.5 for p in problems)
    # --v-max-mm-s 1e-6 / --rate-mm-per-day 1e-6: one problem per cause, with value and limit
    for body_in, field in (
        ({"schedule": "robot", "v_max_mm_s": 1e-6}, "v_max_mm_s"),
        ({"schedule": "fixator", "rate_mm_per_day": 1e-6}, "rate_mm_per_day"),
    ):
        r = client.post(f"{API}/cases/{case_id}/plans", json=body_in)
        assert r.status_code == 422, r.text
        problems = r.json()["problems"]
        assert [p["field"] for p in problems] == [field], problems
        assert problems[0]["value"] == 1e-6 and problems[0]["limit"] is not None
    assert client.get(f"{API}/cases/{case_id}/plans").json()["count"] == 0
    assert jobs.ids == []


def test_the_server_sample_limit_still_applies_below_the_core_limit(
    tmp_path: Path, paper: dict[str, Any]
) -> None:
    client, _jobs = make_client(tmp_path, max_samples=100)
    with client:
        case_id = _case(client, paper)
        # about 45 s at 10 Hz: ~450 rows, inside the core's limit but over this server's 100
        r = client.post(f"{API}/cases/{case_id}/plans", json={"schedule": "robot"})
        assert r.status_code == 422, r.text
        (problem,) = r.json()["problems"]
        assert problem["field"] == "v_max_mm_s" and problem["limit"] == 100
        assert client.post(f"{API}/cases/{case_id}/plans", json={}).status_code == 202


def test_an_unparsable_plan_body_names_the_body(
    api: tuple[TestClient, Recorder], paper: dict[str, Any]
) -> None:
    client, _ = api
    case_id = _case(client, paper)
    r = client.post(
        f"{API}/cases/{case_id}/plans",
        content=b'{"seed": 1,',
        headers={"content-type": "application/json"},
    )
    assert r.status_code == 422
    (problem,) = r.json()["problems"]
    assert problem["field"] == "body" and "invalid JSON" in problem["message"]


def test_kinematics_errors_are_invalid_requests_not_cases(
    api: tuple[TestClient, Recorder],
) -> None:
    client, _ = api
    r = client.post(f"{API}/kinematics/forward", json={"rod_lengths_mm": [[700.0] * 5]})
    assert r.status_code == 422 and r.json()["error"] == "invalid request"
    assert r.json()["problems"][0]["field"] == "rod_lengths_mm[0]"
    r = client.post(f"{API}/kinematics/inverse", json={"poses": [{"position_mm": [0, 0]}]})
    assert r.status_code == 422 and r.json()["error"] == "invalid request"


def test_forward_kinematics_says_whether_the_pose_reached_is_feasible(
    api: tuple[TestClient, Recorder],
) -> None:
    client, _ = api
    ik = client.post(f"{API}/kinematics/inverse", json={"poses": [START]}).json()["items"][0]
    rods = ik["rod_lengths_mm"]
    fk = client.post(
        f"{API}/kinematics/forward", json={"rod_lengths_mm": [rods, [900.0] * 6, [1.0] * 6]}
    ).json()
    good, long, absurd = fk["items"]
    assert good["converged"] and good["feasible"] is True and good["violations"] == []
    assert abs(good["condition_number"] - ik["condition_number"]) < 1e-3
    # rods past the 800 mm maximum reach a pose, but not one the robot can take
    assert long["converged"] and long["feasible"] is False
    kinds = {(v["kind"], v["limit"]) for v in long["violations"]}
    assert ("rod_length_max", 800.0) in kinds
    assert all("rod set 1" in v["message"] for v in long["violations"])
    # no pose at all: feasibility unknown, never claimed
    assert absurd["converged"] is False and absurd["feasible"] is None


def test_schedule_is_404_only_for_a_plan_made_without_one(
    api: tuple[TestClient, Recorder], paper: dict[str, Any]
) -> None:
    """404 when no schedule was asked for; a requested but missing one is 409
    (test_job_hooks: a stopped plan), never "made without a schedule"."""
    client, jobs = api
    case_id = _case(client, paper)
    with_id = client.post(f"{API}/cases/{case_id}/plans", json={"schedule": "robot"}).json()["id"]
    none_id = client.post(f"{API}/cases/{case_id}/plans", json={"seed": 0}).json()["id"]
    assert jobs.run() == ["done", "done"]
    r = client.get(f"{API}/plans/{none_id}/schedule")
    assert r.status_code == 404 and "without a schedule" in r.json()["error"]
    assert client.get(f"{API}/plans/{with_id}/schedule").status_code == 200


def test_a_plan_reads_the_same_from_the_api_and_the_cli(
    api: tuple[TestClient, Recorder],
    paper: dict[str, Any],
    tmp_path: Path,
    capsys: pytest.CaptureFixture[str],
) -> None:
    """Same case, options and seed: the API's plan has every key of ``hexaplan plan --json``
    with the same values apart from timings (pipeline and fixator prescription keys too)."""
    client, jobs = api
    case_id = _case(client, paper)
    options = {"seed": 0, "schedule": "fixator"}
    plan_id = client.post(f"{API}/cases/{case_id}/plans", json=options).json()["id"]
    assert jobs.run() == ["done"]
    plan = client.get(f"{API}/plans/{plan_id}").json()
    path = tmp_path / "case.json"
    path.write_text(json.dumps(paper), encoding="utf-8")
    capsys.readouterr()
    assert main(["plan", str(path), "--json", "--seed", "0", "--schedule", "fixator"]) == 0
    cli = json.loads(capsys.readouterr().out)
    for key in ("attempts", "verdict", "verdict_reason", "certificate", "schedule"):
        assert key in cli, key
    assert cli["verdict"] == "certified"
    assert {"session", "order", "readings_mm"} <= set(cli["schedule"]["rows"][0])
    assert json.dumps(without_timings({k: plan[k] for k in cli}), sort_keys=True) == json.dumps(
        without_timings(cli), sort_keys=True
    )
    # the OpenAPI document names the pipeline keys a client reads
    props = client.get("/openapi.json").json()["components"]["schemas"]["PlanPublic"]
    assert {"status", "verdict", "verdict_reason", "attempts", "schedule"} <= set(
        props["properties"]
    )


def test_schedule_of_a_failed_plan_says_it_failed_and_why(
    api: tuple[TestClient, Recorder], paper: dict[str, Any]
) -> None:
    client, jobs = api
    case_id = _case(client, paper)
    plan_id = client.post(f"{API}/cases/{case_id}/plans", json={"schedule": "robot"}).json()["id"]
    jobs.ids.clear()
    assert execute(jobs.url, plan_id, 1e-4) == "failed"  # a budget no plan can meet
    r = client.get(f"{API}/plans/{plan_id}/schedule")
    assert r.status_code == 409
    assert "failed" in r.json()["error"] and "time budget" in r.json()["error"]
