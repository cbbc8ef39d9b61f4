"""Persistence and the job queue again on a real PostgreSQL server.

The queue test runs two ``hexaplan worker`` processes against one database and
shows every job done exactly once (procrastinate's lock plus the guarded
``queued -> running`` claim).
"""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path
from typing import Any

from api_support import make_client
from fastapi.testclient import TestClient
from sqlalchemy import create_engine, text
from sqlalchemy.engine import make_url

from app.jobs import execute

API = "/api/v1"


def test_persistence_and_recovery_on_postgres(
    tmp_path: Path, postgres_url: str, paper: dict[str, Any]
) -> None:
    client, jobs = make_client(tmp_path, database_url=postgres_url)
    with client:
        assert client.get(f"{API}/ready").json()["database"] == "postgresql"
        case_id = client.post(f"{API}/cases", json=paper).json()["id"]
        client.put(f"{API}/cases/{case_id}", json={**paper, "name": "edited"})
        plan_id = client.post(f"{API}/cases/{case_id}/plans", json={"seed": 5}).json()["id"]
        assert jobs.ids == [plan_id]  # a dispatcher override: the test runs the job
        assert execute(postgres_url, plan_id, 120.0) == "done"
        assert execute(postgres_url, plan_id, 120.0) == "skipped"
        plan = client.get(f"{API}/plans/{plan_id}").json()
        assert plan["status"] == "exact" and plan["seed"] == 5 and plan["case_version"] == 2
        assert (
            client.get(f"{API}/cases/{case_id}", params={"version": 1}).json()["case"]["name"]
            == "paper"
        )
        seed = 2**63 - 1  # the whole seed range is stored
        big = client.post(f"{API}/cases/{case_id}/plans", json={"seed": seed}).json()["id"]
        assert client.get(f"{API}/plans/{big}").json()["seed"] == seed


def _procrastinate_rows(url: str) -> list[tuple[str, str]]:
    engine = create_engine(make_url(url).set(drivername="postgresql+psycopg"))
    with engine.connect() as conn:
        rows = conn.execute(
            text("SELECT args->>'job_id', status FROM procrastinate_jobs ORDER BY id")
        ).all()
    engine.dispose()
    return [(r[0], r[1]) for r in rows]


def test_two_workers_share_the_queue_each_job_done_exactly_once(
    tmp_path: Path, postgres_url: str, paper: dict[str, Any]
) -> None:
    from app.config import Settings
    from app.main import create_app

    settings = Settings(database_url=postgres_url, queue_max=100)
    n_jobs = 12
    with TestClient(create_app(settings)) as client:  # the real dispatcher: procrastinate
        case_id = client.post(f"{API}/cases", json=paper).json()["id"]
        ids = [
            client.post(f"{API}/cases/{case_id}/plans", json={"seed": k, "raw": True}).json()["id"]
            for k in range(n_jobs)
        ]
        env = {**os.environ, "HEXAPLAN_DATABASE_URL": postgres_url}
        workers = [
            subprocess.Popen(
                [sys.executable, "-m", "app.cli", "worker", "--once"],
                env=env,
                stdout=subprocess.DEVNULL,
                stderr=subprocess.PIPE,
            )
            for _ in range(2)
        ]
        for w in workers:
            _out, err = w.communicate(timeout=240)
            assert w.returncode == 0, err.decode()[-2000:]
        plans = [client.get(f"{API}/plans/{i}").json() for i in ids]
    assert all(p["job"]["state"] == "done" for p in plans), [p["job"] for p in plans]
    assert all(p["job"]["attempts"] == 1 for p in plans)  # claimed once, run once
    assert all(p["status"] == "exact" for p in plans)
    rows = _procrastinate_rows(postgres_url)
    assert sorted(r[0] for r in rows) == sorted(ids)  # one queue entry per job
    assert {r[1] for r in rows} == {"succeeded"}
    pids = {str(w.pid) for w in workers}
    ran_by = [p["job"]["worker"].rsplit(":", 1)[1] for p in plans]
    assert set(ran_by) == pids, ran_by  # both workers took jobs


def test_job_of_a_killed_worker_is_failed_and_retryable(
    tmp_path: Path, postgres_url: str, paper: dict[str, Any]
) -> None:
    import signal
    import time

    from app.config import Settings
    from app.main import create_app

    env = {**os.environ, "HEXAPLAN_DATABASE_URL": postgres_url, "HEXAPLAN_STALLED_AFTER_S": "1"}
    cmd = [sys.executable, "-m", "app.cli", "worker"]
    with TestClient(create_app(Settings(database_url=postgres_url))) as client:
        case_id = client.post(f"{API}/cases", json=paper).json()["id"]
        plan_id = client.post(f"{API}/cases/{case_id}/plans", json={"schedule": "fixator"}).json()[
            "id"
        ]
        worker = subprocess.Popen(cmd, env=env, stderr=subprocess.DEVNULL)
        deadline = time.monotonic() + 60
        while client.get(f"{API}/plans/{plan_id}").json()["job"]["state"] != "running":
            assert time.monotonic() < deadline
            time.sleep(0.05)
        worker.send_signal(signal.SIGKILL)
        worker.wait()
        time.sleep(1.5)  # its heartbeat goes stale
        # a new worker fails the dead one's job on start (the queue is then empty)
        subprocess.run([*cmd, "--once"], env=env, check=True, timeout=120)
        plan = client.get(f"{API}/plans/{plan_id}").json()
        assert plan["job"]["state"] == "failed" and "retry" in plan["job"]["error"].lower()
        assert client.post(f"{API}/plans/{plan_id}/retry").status_code == 202
        subprocess.run([*cmd, "--once"], env=env, check=True, timeout=120)
        plan = client.get(f"{API}/plans/{plan_id}").json()
    assert plan["job"]["state"] == "done" and plan["job"]["attempts"] == 2
