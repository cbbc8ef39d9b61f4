"""Plans as jobs: state, stored inputs, reproduction, smoothing record, schedule, recovery."""

from __future__ import annotations

import copy
import csv
import io
import json
from pathlib import Path
from typing import Any

from api_support import Recorder, make_client
from fastapi.testclient import TestClient

from app.jobs import execute
from app.schemas.case import validate_case
from app.schemas.options import PlanOptions
from app.services.cases import problem_from_case
from app.services.planning import plan_with_options

API = "/api/v1"
TIMINGS = {"time_s", "plan_time_s", "postprocess_time_s", "wall_time_s"}


def without_timings(x: Any) -> Any:
    if isinstance(x, dict):
        return {k: without_timings(v) for k, v in x.items() if k not in TIMINGS}
    if isinstance(x, list):
        return [without_timings(v) for v in x]
    return x


def new_case(client: TestClient, case: dict[str, Any]) -> str:
    r = client.post(f"{API}/cases", json=case)
    assert r.status_code == 201, r.text
    case_id: str = r.json()["id"]
    return case_id


def test_plan_job_runs_and_reads_like_the_cli(
    api: tuple[TestClient, Recorder], paper: dict[str, Any]
) -> None:
    client, jobs = api
    case_id = new_case(client, paper)
    r = client.post(f"{API}/cases/{case_id}/plans", json={"seed": 3, "schedule": "robot"})
    assert r.status_code == 202
    plan_id = r.json()["id"]
    assert r.headers["location"] == f"{API}/plans/{plan_id}"
    queued = client.get(f"{API}/plans/{plan_id}").json()
    assert queued["job"]["state"] == "queued" and "status" not in queued
    assert jobs.run() == ["done"]
    plan = client.get(f"{API}/plans/{plan_id}").json()
    assert plan["job"]["state"] == "done" and plan["job"]["progress"] == 1.0
    assert plan["status"] == "exact" and plan["certificate"]["passed"] is True
    assert plan["seed"] == 3 and plan["options"]["schedule"] == "robot"
    assert plan["ok"] is True and plan["software_version"]
    for key in ("trajectory", "schedule", "waypoints", "path_length_mm", "clearance_buffer_mm"):
        assert key in plan
    # the schedule, JSON and CSV
    sched = client.get(f"{API}/plans/{plan_id}/schedule", params={"kind": "robot"}).json()
    assert sched["kind"] == "robot" and sched["usable"] is True
    text = client.get(f"{API}/plans/{plan_id}/schedule", params={"format": "csv"}).text
    rows = list(csv.reader(io.StringIO(text)))
    assert rows[0][:2] == ["t_s", "rod1_mm"] and len(rows) == len(sched["t_s"]) + 1
    r = client.get(f"{API}/plans/{plan_id}/schedule", params={"kind": "fixator"})
    assert r.status_code == 404
    # the same job again is not run twice
    assert execute(jobs.url, plan_id, 60.0) == "skipped"


def test_plan_is_reproduced_from_its_record(
    api: tuple[TestClient, Recorder], paper: dict[str, Any]
) -> None:
    client, jobs = api
    case_id = new_case(client, paper)
    plan_id = client.post(
        f"{API}/cases/{case_id}/plans", json={"seed": 7, "smooth": True, "v_max_mm_s": 3.0}
    ).json()["id"]
    jobs.run()
    plan = client.get(f"{API}/plans/{plan_id}").json()
    version = client.get(f"{API}/cases/{case_id}", params={"version": plan["case_version"]})
    problem = problem_from_case(validate_case(version.json()["case"], reachability=False))
    again = plan_with_options(problem, PlanOptions.model_validate(plan["options"])).data
    stored = {k: v for k, v in plan.items() if k in again}
    assert set(stored) == set(again)
    a = json.dumps(without_timings(stored), sort_keys=True)
    b = json.dumps(without_timings(again), sort_keys=True)
    assert a == b


def test_plan_points_at_the_version_it_was_made_from(
    api: tuple[TestClient, Recorder], paper: dict[str, Any]
) -> None:
    client, jobs = api
    case_id = new_case(client, paper)
    plan_id = client.post(f"{API}/cases/{case_id}/plans", json={}).json()["id"]
    edited = copy.deepcopy(paper)
    edited["obstacles"] = []
    assert client.put(f"{API}/cases/{case_id}", json=edited).json()["version"] == 2
    jobs.run()
    plan = client.get(f"{API}/plans/{plan_id}").json()
    assert plan["case_version"] == 1
    listing = client.get(f"{API}/cases/{case_id}/plans").json()
    assert listing["count"] == 1 and listing["items"][0]["id"] == plan_id


def test_smoothing_is_a_new_derived_certified_record(
    api: tuple[TestClient, Recorder], paper: dict[str, Any]
) -> None:
    client, jobs = api
    case_id = new_case(client, paper)
    # planned with a motion, so with the execution buffer (a bare plan has none, and its
    # re-smoothing may then fail the certificate, which says so)
    plan_id = client.post(f"{API}/cases/{case_id}/plans", json={"seed": 1, "smooth": True}).json()[
        "id"
    ]
    r = client.post(f"{API}/plans/{plan_id}/smoothing", json={"schedule": "robot"})
    assert r.status_code == 409  # not done yet
    jobs.run()
    parent = client.get(f"{API}/plans/{plan_id}").json()
    assert parent["schedule"] is None and parent["options"]["v_max_mm_s"] == 2.0
    r = client.post(
        f"{API}/plans/{plan_id}/smoothing", json={"schedule": "robot", "v_max_mm_s": 1.5}
    )
    assert r.status_code == 202
    derived_id = r.json()["id"]
    jobs.run()
    derived = client.get(f"{API}/plans/{derived_id}").json()
    assert derived["kind"] == "smoothing" and derived["derived_from"] == plan_id
    assert derived["certificate"]["passed"] is True and derived["ok"] is True
    assert derived["options"]["v_max_mm_s"] == 1.5 and derived["seed"] == 1
    assert derived["waypoints"] == parent["waypoints"]  # not re-planned
    assert derived["schedule"]["usable"] is True
    slower = derived["trajectory"]["t_s"][-1] > parent["trajectory"]["t_s"][-1]
    assert slower  # re-timed at 1.5 mm/s instead of 2
    assert derived["verdict"] == "certified" and derived["attempts"] == []
    assert client.get(f"{API}/plans/{plan_id}").json() == parent  # the parent is unchanged
    # the verdict is the re-smoothing's own: a fixator's buffer (one graduation, 0.5 mm)
    # around a path planned with 0.1 mm fails, and the record said "certified" (the
    # parent's verdict), which the page showed
    r = client.post(f"{API}/plans/{plan_id}/smoothing", json={"schedule": "fixator"})
    jobs.run()
    failed = client.get(f"{API}/plans/{r.json()['id']}").json()
    assert failed["ok"] is False and failed["certificate"]["passed"] is False
    assert failed["verdict"] == "not_certified"
    assert failed["verdict_reason"].startswith("motion refused: ")
    assert failed["schedule"]["usable"] is False


def test_invalid_options_are_422_and_store_nothing(
    api: tuple[TestClient, Recorder], paper: dict[str, Any]
) -> None:
    client, jobs = api
    case_id = new_case(client, paper)
    for body in (
        {"seed": -1},
        {"seed": "1"},
        {"planner": "dijkstra"},
        {"v_max_mm_s": 0},
        {"smooth": 1},
        {"unknown": True},
    ):
        r = client.post(f"{API}/cases/{case_id}/plans", json=body)
        assert r.status_code == 422, body
        assert r.json()["problems"][0]["field"], r.json()
    # in range, but the schedule would have millions of rows
    r = client.post(
        f"{API}/cases/{case_id}/plans",
        json={"schedule": "robot", "v_max_mm_s": 1e-3, "sample_rate_hz": 1000.0},
    )
    assert r.status_code == 422 and r.json()["problems"][0]["field"] == "v_max_mm_s"
    assert client.get(f"{API}/cases/{case_id}/plans").json()["count"] == 0
    assert jobs.ids == []
    assert client.post(f"{API}/cases/nope/plans", json={}).status_code == 404


def test_full_queue_is_503_with_retry_after(tmp_path: Path, paper: dict[str, Any]) -> None:
    client, jobs = make_client(tmp_path, queue_max=2)
    with client:
        case_id = new_case(client, paper)
        for _ in range(2):
            assert client.post(f"{API}/cases/{case_id}/plans", json={}).status_code == 202
        r = client.post(f"{API}/cases/{case_id}/plans", json={})
        assert r.status_code == 503 and r.headers["retry-after"] == "10"
        assert "queue full" in r.json()["error"]
        assert client.get(f"{API}/cases/{case_id}/plans").json()["count"] == 2
        jobs.run()
        assert client.post(f"{API}/cases/{case_id}/plans", json={}).status_code == 202


def test_job_running_when_the_server_died_is_failed_and_retryable(
    tmp_path: Path, paper: dict[str, Any]
) -> None:
    client, _jobs = make_client(tmp_path)
    with client:
        case_id = new_case(client, paper)
        running = client.post(f"{API}/cases/{case_id}/plans", json={}).json()["id"]
        queued = client.post(f"{API}/cases/{case_id}/plans", json={"seed": 2}).json()["id"]
        from app import repositories as repo

        with client.app.state.sessions.begin() as s:  # type: ignore[attr-defined]
            assert repo.claim_job(s, job_id=running)  # a worker had started it, then died
    # a new server on the same database
    client2, jobs2 = make_client(tmp_path)
    with client2:
        plan = client2.get(f"{API}/plans/{running}").json()
        assert plan["job"]["state"] == "failed" and "retry" in plan["job"]["error"].lower()
        assert client2.get(f"{API}/cases/{case_id}").status_code == 200
        assert jobs2.ids == [queued]  # queued work is handed on, not lost
        r = client2.post(f"{API}/plans/{running}/retry")
        assert r.status_code == 202 and r.json()["job"]["state"] == "queued"
        assert sorted(jobs2.run()) == ["done", "done"]
        plan = client2.get(f"{API}/plans/{running}").json()
        assert plan["job"]["state"] == "done" and plan["job"]["attempts"] == 2
        assert client2.post(f"{API}/plans/{running}/retry").status_code == 409


def test_a_failing_job_says_why(api: tuple[TestClient, Recorder], paper: dict[str, Any]) -> None:
    client, jobs = api
    case_id = new_case(client, paper)
    plan_id = client.post(f"{API}/cases/{case_id}/plans", json={}).json()["id"]
    assert execute(jobs.url, plan_id, 1e-4) == "failed"  # a budget no plan can meet
    jobs.ids.clear()
    plan = client.get(f"{API}/plans/{plan_id}").json()
    assert plan["job"]["state"] == "failed"
    assert "planning time budget of 0.0001 s" in plan["job"]["error"]
    assert "status" not in plan


def test_kinematics_and_default_robot(api: tuple[TestClient, Recorder]) -> None:
    client, _ = api
    robot = client.get(f"{API}/robot/default").json()
    assert robot["robot"]["rod_length_max_mm"] == 800.0
    assert len(robot["geometry"]["base_joints_mm"]) == 6
    start = {"position_mm": [10.0, 10.0, 560.0], "euler_deg": [12.0, 15.0, 10.0]}
    ik = client.post(f"{API}/kinematics/inverse", json={"poses": [start]}).json()
    rods = ik["items"][0]["rod_lengths_mm"]
    assert ik["items"][0]["feasible"] is True and 600 < min(rods) < max(rods) < 710
    fk = client.post(f"{API}/kinematics/forward", json={"rod_lengths_mm": [rods]}).json()
    item = fk["items"][0]
    assert item["converged"] is True
    assert all(
        abs(a - b) < 1e-3 for a, b in zip(item["position_mm"], start["position_mm"], strict=True)
    )
    assert all(
        abs(a - b) < 1e-3 for a, b in zip(item["euler_deg"], start["euler_deg"], strict=True)
    )
    bad = client.post(f"{API}/kinematics/forward", json={"rod_lengths_mm": [[700.0] * 5]})
    assert bad.status_code == 422


def test_benchmark_job_tables(api: tuple[TestClient, Recorder], paper: dict[str, Any]) -> None:
    client, jobs = api
    case_id = new_case(client, paper)
    r = client.post(
        f"{API}/cases/{case_id}/benchmarks",
        json={"planners": ["rrt-connect", "prm"], "repetitions": 2},
    )
    assert r.status_code == 202
    bench_id = r.json()["id"]
    assert client.get(f"{API}/benchmarks/{bench_id}/tables").status_code == 409
    assert jobs.run() == ["done"]
    bench = client.get(f"{API}/benchmarks/{bench_id}").json()
    rows = bench["tables"]["rows"]
    assert [row["planner"] for row in rows] == ["rrt-connect", "prm"]
    assert all(row["runs"] == 2 for row in rows)
    text = client.get(f"{API}/benchmarks/{bench_id}/tables", params={"format": "csv"}).text
    assert text.splitlines()[0].startswith("planner")
    big = client.post(f"{API}/cases/{case_id}/benchmarks", json={"repetitions": 101})
    assert big.status_code == 422 and big.json()["problems"][0]["limit"] == 100
    # a planner named twice ran every seed twice and printed two identical rows
    twice = client.post(f"{API}/cases/{case_id}/benchmarks", json={"planners": ["prm", "prm"]})
    assert twice.status_code == 422
    (problem,) = twice.json()["problems"]
    assert problem["field"] == "planners" and "distinct" in problem["message"]


def test_local_pool_survives_a_killed_worker(tmp_path: Path, paper: dict[str, Any]) -> None:
    """A worker killed mid-job (out of memory, say): that job fails, the next one runs."""
    import os
    import signal
    import time as _time

    from app.config import Settings
    from app.jobs import LocalPool
    from app.main import create_app

    settings = Settings(sqlite_path=tmp_path / "pool.db", job_workers=1)
    with TestClient(create_app(settings)) as client:
        pool: LocalPool = client.app.state.dispatcher  # type: ignore[attr-defined]
        case_id = new_case(client, paper)
        first = client.post(f"{API}/cases/{case_id}/plans", json={"schedule": "fixator"})
        first_id = first.json()["id"]
        deadline = _time.monotonic() + 30
        while client.get(f"{API}/plans/{first_id}").json()["job"]["state"] != "running":
            assert _time.monotonic() < deadline
            _time.sleep(0.02)
        for p in list(pool.pool._processes.values()):  # type: ignore[union-attr]
            os.kill(p.pid, signal.SIGKILL)
        while client.get(f"{API}/plans/{first_id}").json()["job"]["state"] == "running":
            assert _time.monotonic() < deadline
            _time.sleep(0.05)
        failed = client.get(f"{API}/plans/{first_id}").json()["job"]
        assert failed["state"] == "failed" and "worker process died" in failed["error"]
        second = client.post(f"{API}/cases/{case_id}/plans", json={}).json()["id"]
        while client.get(f"{API}/plans/{second}").json()["job"]["state"] in ("queued", "running"):
            assert _time.monotonic() < deadline + 30
            _time.sleep(0.05)
        assert client.get(f"{API}/plans/{second}").json()["job"]["state"] == "done"


class _BrokenQueue:
    async def submit(self, job_id: str) -> None:
        raise ConnectionError("queue database unreachable")

    def close(self) -> None:
        pass


def test_a_job_that_cannot_be_queued_is_503_and_stored_failed(
    tmp_path: Path, paper: dict[str, Any]
) -> None:
    from app.config import Settings
    from app.main import create_app

    app = create_app(Settings(sqlite_path=tmp_path / "q.db"), dispatcher=_BrokenQueue())
    with TestClient(app) as client:
        case_id = new_case(client, paper)
        r = client.post(f"{API}/cases/{case_id}/plans", json={})
        assert r.status_code == 503 and r.headers["retry-after"] == "10"
        (plan,) = client.get(f"{API}/cases/{case_id}/plans").json()["items"]
        assert plan["job"]["state"] == "failed"
        assert "could not be queued" in plan["job"]["error"]


def test_contact_optimisation_is_a_plan_option_stored_with_the_plan(
    api: tuple[TestClient, Recorder],
) -> None:
    """A hospital system can ask for the local polish only (``"contact_optimisation":
    false``): the path then turns near the start-goal turn; the default leans (more
    rotation, less translation). The option is stored with the plan."""
    client, jobs = api
    suite = Path(__file__).resolve().parents[3] / "benchmarks" / "suite" / "sixdof_dock.json"
    case_id = new_case(client, json.loads(suite.read_text(encoding="utf-8"))["case"])
    ids = [
        client.post(f"{API}/cases/{case_id}/plans", json={"orientation": "plan", **extra}).json()[
            "id"
        ]
        for extra in ({}, {"contact_optimisation": False})
    ]
    assert jobs.run() == ["done", "done"]
    on, off = (client.get(f"{API}/plans/{i}").json() for i in ids)
    assert on["options"]["contact_optimisation"] is None  # auto: a path alone, on
    assert off["options"]["contact_optimisation"] is False
    assert on["status"] == off["status"] == "exact"
    assert off["rotation_deg"] < 25.0 < 40.0 < on["rotation_deg"]
    assert on["path_length_mm"] < off["path_length_mm"]
    r = client.post(f"{API}/cases/{case_id}/plans", json={"contact_optimisation": "no"})
    assert r.status_code == 422
