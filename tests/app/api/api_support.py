"""Shared helpers of the API tests: the app on a temporary SQLite file, jobs run on demand."""

from __future__ import annotations

import json
import os
import signal
import socket
import subprocess
import sys
import time
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path
from typing import Any

import httpx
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


def free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        port: int = s.getsockname()[1]
        return port


@contextmanager
def serve(
    db: Path, port: int, env: dict[str, str] | None = None
) -> Iterator[subprocess.Popen[bytes]]:
    """``hexaplan serve`` in its own process group; stopped (SIGTERM) unless already dead."""
    env = {
        **os.environ,
        "HEXAPLAN_API_TOKENS": TOKEN,
        "HEXAPLAN_JOB_WORKERS": "1",
        **(env or {}),
    }
    proc = subprocess.Popen(
        [sys.executable, "-m", "app.cli", "serve", "--port", str(port), "--db", str(db)],
        env=env,
        stdout=subprocess.DEVNULL,
        stderr=subprocess.PIPE,
        start_new_session=True,
    )
    try:
        deadline = time.monotonic() + 30
        while True:
            try:
                if httpx.get(f"http://127.0.0.1:{port}/health", timeout=1).status_code == 200:
                    break
            except httpx.TransportError:
                pass
            if proc.poll() is not None or time.monotonic() > deadline:
                raise RuntimeError(f"server did not start: {proc.stderr.read()!r}")  # type: ignore[union-attr]
            time.sleep(0.1)
        yield proc
    finally:
        if proc.poll() is None:
            proc.send_signal(signal.SIGTERM)
            try:
                proc.wait(timeout=20)
            except subprocess.TimeoutExpired:
                os.killpg(proc.pid, signal.SIGKILL)
                proc.wait()
        if proc.stderr is not None:
            proc.stderr.close()
