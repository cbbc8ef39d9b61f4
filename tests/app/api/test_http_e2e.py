"""End to end over real HTTP against ``hexaplan serve`` (a subprocess), and a crash."""

from __future__ import annotations

import copy
import csv
import io
import os
import signal
import time
from pathlib import Path
from typing import Any

import httpx
from api_support import TOKEN, free_port, paper_case, serve

HEADERS = {"Authorization": f"Bearer {TOKEN}"}


def poll(client: httpx.Client, url: str, states: set[str], timeout_s: float = 60) -> Any:
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        body = client.get(url).json()
        if body["job"]["state"] in states:
            return body
        time.sleep(0.05)
    raise AssertionError(f"{url} never reached {states}: {body['job']}")


def test_paper_case_end_to_end_over_http(tmp_path: Path) -> None:
    port = free_port()
    base = f"http://127.0.0.1:{port}/api/v1"
    with serve(tmp_path / "e2e.db", port) as proc, httpx.Client(headers=HEADERS) as client:
        assert httpx.get(f"{base}/cases").status_code == 401  # no token
        r = client.post(f"{base}/cases", json=paper_case())
        assert r.status_code == 201
        case_id = r.json()["id"]
        r = client.post(f"{base}/cases/{case_id}/plans", json={"seed": 0, "schedule": "robot"})
        assert r.status_code == 202
        plan = poll(client, f"http://127.0.0.1:{port}{r.json()['url']}", {"done", "failed"})
        assert plan["job"]["state"] == "done", plan["job"]
        assert plan["status"] == "exact" and plan["certificate"]["passed"] is True
        r = client.get(f"{base}/plans/{plan['id']}/schedule", params={"format": "csv"})
        assert r.status_code == 200 and r.headers["content-type"].startswith("text/csv")
        rows = list(csv.reader(io.StringIO(r.text)))
        assert rows[0][0] == "t_s" and len(rows) > 10
        assert float(rows[-1][0]) == plan["schedule"]["t_s"][-1]
        # a start pose with a rod past 800 mm: 422 naming the rod, its length and the limit
        bad = copy.deepcopy(paper_case())
        bad["start"]["position_mm"] = [10.0, 10.0, 760.0]
        bad["workspace"]["high_mm"] = [45.0, 45.0, 800.0]
        r = client.post(f"{base}/cases", json=bad)
        assert r.status_code == 422
        assert any(
            p["field"].startswith("start.rod_lengths[") and p["limit"] == 800.0
            for p in r.json()["problems"]
        )
        assert client.get(f"{base}/cases").json()["count"] == 1
        # SIGTERM: a clean stop (uvicorn re-raises the signal once shut down)
        proc.send_signal(signal.SIGTERM)
        assert proc.wait(timeout=20) in (0, -signal.SIGTERM)
        assert proc.stderr is not None
        log = proc.stderr.read().decode()
        assert "Application shutdown complete" in log
        assert "paper" not in log  # no case names (possible patient identifiers) in the log


def test_sigkill_during_a_plan_job_then_restart(tmp_path: Path) -> None:
    db = tmp_path / "crash.db"
    port = free_port()
    base = f"http://127.0.0.1:{port}/api/v1"
    with serve(db, port) as proc, httpx.Client(headers=HEADERS) as client:
        case_id = client.post(f"{base}/cases", json=paper_case()).json()["id"]
        # a benchmark-sized plan job: long enough to be caught running
        r = client.post(f"{base}/cases/{case_id}/plans", json={"schedule": "fixator"})
        plan_id = r.json()["id"]
        poll(client, f"{base}/plans/{plan_id}", {"running"}, timeout_s=30)
        os.killpg(proc.pid, signal.SIGKILL)  # the server and its workers, mid-job
        proc.wait()
    with serve(db, port), httpx.Client(headers=HEADERS) as client:
        assert client.get(f"{base}/cases/{case_id}").json()["case"]["name"] == "paper"
        plan = client.get(f"{base}/plans/{plan_id}").json()
        assert plan["job"]["state"] == "failed", plan["job"]
        assert "retry" in plan["job"]["error"].lower()
        r = client.post(f"{base}/plans/{plan_id}/retry")
        assert r.status_code == 202
        plan = poll(client, f"{base}/plans/{plan_id}", {"done", "failed"})
        assert plan["job"]["state"] == "done" and plan["job"]["attempts"] == 2
