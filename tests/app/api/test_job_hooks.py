"""The job's plug-in points: ``progress`` and ``should_stop`` reach the pipeline; the stored
progress stays in [0, 1], never goes back, and says 1 only with the result."""

from __future__ import annotations

import itertools
import math
from pathlib import Path
from typing import Any

from api_support import make_client
from fastapi.testclient import TestClient

from app import repositories as repo
from app.db import make_engine, session_factory
from app.jobs import _Throttled, run_plan

API = "/api/v1"


def _queued_plan(client: TestClient, case: dict[str, Any], body: dict[str, Any]) -> str:
    r = client.post(f"{API}/cases", json=case)
    assert r.status_code == 201, r.text
    r = client.post(f"{API}/cases/{r.json()['id']}/plans", json=body)
    assert r.status_code == 202, r.text
    plan_id: str = r.json()["id"]
    return plan_id


def test_run_plan_passes_progress_to_the_pipeline(tmp_path: Path, paper: dict[str, Any]) -> None:
    client, jobs = make_client(tmp_path)
    with client:
        plan_id = _queued_plan(client, paper, {"seed": 0})
        jobs.ids.clear()
        seen: list[float] = []
        sessions = session_factory(make_engine(jobs.url))
        state = run_plan(plan_id, lambda: False, seen.append, sessions=sessions)
        assert state == "done"
        # the pipeline's own reports: a start and an end, each in [0, 1], never decreasing
        assert len(seen) >= 2 and seen[0] == 0.0 and seen[-1] == 1.0
        assert all(0.0 <= f <= 1.0 for f in seen)
        assert all(a <= b for a, b in itertools.pairwise(seen))
        plan = client.get(f"{API}/plans/{plan_id}").json()
        assert plan["job"]["state"] == "done" and plan["job"]["progress"] == 1.0


def test_run_plan_passes_should_stop_to_the_pipeline(tmp_path: Path, paper: dict[str, Any]) -> None:
    client, jobs = make_client(tmp_path)
    with client:
        plan_id = _queued_plan(client, paper, {"seed": 0, "schedule": "robot"})
        jobs.ids.clear()
        sessions = session_factory(make_engine(jobs.url))
        assert run_plan(plan_id, lambda: True, lambda _f: None, sessions=sessions) == "done"
        plan = client.get(f"{API}/plans/{plan_id}").json()
        # stopped before the first attempt: an answer that says so, not a usable plan
        assert plan["status"] == "stopped" and plan["verdict"] == "stopped"
        assert "stopped" in plan["verdict_reason"] and plan["ok"] is False
        r = client.get(f"{API}/plans/{plan_id}/schedule")
        assert r.status_code == 409


def test_a_pipeline_stopped_by_the_time_budget_fails_the_job_retryably(
    tmp_path: Path, paper: dict[str, Any]
) -> None:
    """Past the budget the job fails and says so (README), also when the pipeline stopped
    itself at the deadline during a motion: it was stored done, verdict "stopped", and
    its retry was refused (only a failed plan can be retried)."""
    client, jobs = make_client(tmp_path)
    with client:
        plan_id = _queued_plan(client, paper, {"seed": 0, "schedule": "robot"})
        jobs.ids.clear()
        sessions = session_factory(make_engine(jobs.url))
        state = run_plan(
            plan_id,
            lambda: True,
            lambda _f: None,
            sessions=sessions,
            time_budget_s=2.0,
            past_deadline=lambda: True,
        )
        assert state == "failed"
        job = client.get(f"{API}/plans/{plan_id}").json()["job"]
        assert job["state"] == "failed"
        assert "exceeded the planning time budget of 2 s" in job["error"]
        assert client.post(f"{API}/plans/{plan_id}/retry").status_code == 202


def test_stored_progress_is_bounded_monotone_and_keeps_stage_reports(
    tmp_path: Path, paper: dict[str, Any]
) -> None:
    client, jobs = make_client(tmp_path)
    with client:
        plan_id = _queued_plan(client, paper, {"seed": 0})
        sessions = session_factory(make_engine(jobs.url))
        with sessions.begin() as s:
            assert repo.claim_job(s, job_id=plan_id)

        def stored() -> float:
            return float(client.get(f"{API}/plans/{plan_id}").json()["job"]["progress"])

        report = _Throttled(sessions, plan_id, every_s=3600.0, step=0.05)
        expected = [
            (0.0, 0.0),
            (0.3, 0.3),  # a stage report right after another: kept (moved by >= step)
            (0.31, 0.3),  # a small move within every_s: throttled
            (0.2, 0.3),  # never back
            (math.nan, 0.3),
            (-1.0, 0.3),
            (7.0, 0.99),  # clipped; 1.0 is written only with the result
        ]
        for fraction, want in expected:
            report(fraction)
            assert stored() == want, fraction
        jobs.ids.clear()


def test_progress_counts_up_while_a_job_runs(tmp_path: Path, paper: dict[str, Any]) -> None:
    """With a recorder wrapped around the real writer, the row sees the pipeline's figures."""
    client, jobs = make_client(tmp_path)
    with client:
        plan_id = _queued_plan(client, paper, {"seed": 1})
        jobs.ids.clear()
        sessions = session_factory(make_engine(jobs.url))
        writer = _Throttled(sessions, plan_id, every_s=0.0)
        rows: list[float] = []

        def progress(fraction: float) -> None:
            writer(fraction)
            with sessions() as s:
                job = repo.get_job(s, job_id=plan_id, kinds=("plan",))
                assert job is not None
                rows.append(float(job.progress))

        assert run_plan(plan_id, lambda: False, progress, sessions=sessions) == "done"
        assert rows and all(0.0 <= f <= 0.99 for f in rows)
        assert all(a <= b for a, b in itertools.pairwise(rows))
        assert client.get(f"{API}/plans/{plan_id}").json()["job"]["progress"] == 1.0
