"""``GET /api/v1/scene``, the settings, and the scene reading plans from the app's database."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import httpx
import pytest
from fastapi.testclient import TestClient
from pydantic import ValidationError
from scene_support import HeadlessClient, paper_case, wait_for

from app.config import Settings
from app.jobs import execute
from app.main import create_app
from app.scene.source import DatabasePlanSource


class Recorder:
    """Records job ids; :meth:`run` executes them here."""

    def __init__(self, url: str) -> None:
        self.url, self.ids = url, []  # type: ignore[var-annotated]

    async def submit(self, job_id: str) -> None:
        self.ids.append(job_id)

    def close(self) -> None:
        pass

    def run(self) -> None:
        for job_id in self.ids:
            assert execute(self.url, job_id, 120.0) == "done"
        self.ids.clear()


def _client(tmp_path: Path, **settings: Any) -> tuple[TestClient, Recorder]:
    s = Settings(sqlite_path=tmp_path / "h.db", **settings)
    rec = Recorder(s.url)
    return TestClient(create_app(s, dispatcher=rec)), rec


def test_scene_disabled_answers_503_with_detail(tmp_path: Path) -> None:
    client, _ = _client(tmp_path, viser_enabled=False)
    with client:
        r = client.get("/api/v1/scene")
    assert r.status_code == 503
    assert "HEXAPLAN_VISER_ENABLED" in r.json()["detail"]
    assert r.json()["error"] == r.json()["detail"]


def test_scene_url_serves_the_viser_client_and_shows_the_newest_plan(tmp_path: Path) -> None:
    client, rec = _client(tmp_path, viser_enabled=True, viser_port=0)
    with client:
        r = client.get("/api/v1/scene")
        assert r.status_code == 200
        body = r.json()
        assert body["url"] == f"http://127.0.0.1:{body['port']}/" and body["port"] > 0
        page = httpx.get(body["url"], timeout=10)
        assert page.status_code == 200 and "<html" in page.text.lower()

        case = client.post("/api/v1/cases", json=paper_case()).json()
        plan = client.post(f"/api/v1/cases/{case['id']}/plans", json={"seed": 0}).json()
        rec.run()
        source = DatabasePlanSource(client.app.state.sessions)  # type: ignore[attr-defined]
        newest = source.newest_plan()
        assert newest is not None and newest.id == plan["id"]
        assert [e.id for e in source.cases()] == [case["id"]]
        assert [e.id for e in source.plans(case["id"])] == [plan["id"]]
        stored = source.load(plan["id"])
        assert stored is not None and stored.result["status"] == "exact"
        assert stored.case_data["name"] == "paper"

        scene = client.app.state.scene  # type: ignore[attr-defined]
        tab = HeadlessClient(scene.port)
        try:
            wait_for(lambda: scene.sessions)
            (session,) = scene.sessions.values()
            assert session.plan_id == plan["id"]  # a new tab shows its own, newest plan
            assert session.content.motion.unit == "mm"  # planned without a trajectory
        finally:
            tab.close()
    assert client.app.state.scene is None  # type: ignore[attr-defined]  # stopped with the app


def test_a_non_loopback_scene_needs_a_token() -> None:
    with pytest.raises(ValidationError, match="viser_host"):
        Settings(viser_host="0.0.0.0")
    s = Settings(viser_host="0.0.0.0", api_tokens="t" * 20)  # type: ignore[arg-type]
    assert s.viser_host == "0.0.0.0"
    assert Settings(viser_host="0.0.0.0", viser_enabled=False).viser_enabled is False
