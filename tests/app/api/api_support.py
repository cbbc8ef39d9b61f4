"""Shared helpers of the API tests: the app on a temporary SQLite file, jobs run on demand."""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

from fastapi.testclient import TestClient

from app.config import Settings
from app.jobs import execute
from app.main import create_app

ROOT = Path(__file__).resolve().parents[3]
TOKEN = "test-token-0123456789abcdef"


class Recorder:
    """A dispatcher that only records job ids; :meth:`run` executes them here, in order."""

    def __init__(self) -> None:
        self.ids: list[str] = []
        self.url = ""

    async def submit(self, job_id: str) -> None:
        self.ids.append(job_id)

    def close(self) -> None:
        pass

    def run(self) -> list[str]:
        states = [execute(self.url, job_id, 120.0) for job_id in self.ids]
        self.ids.clear()
        return states


def paper_case() -> dict[str, Any]:
    data: dict[str, Any] = json.loads((ROOT / "examples" / "paper_case.json").read_text())
    return data


def make_client(tmp_path: Path, **overrides: Any) -> tuple[TestClient, Recorder]:
    settings = Settings(sqlite_path=tmp_path / "hexaplan.db", **overrides)
    recorder = Recorder()
    recorder.url = settings.url
    return TestClient(create_app(settings, dispatcher=recorder)), recorder
