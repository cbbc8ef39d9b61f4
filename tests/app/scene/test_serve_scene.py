"""``hexaplan serve`` starts the 3D scene and stops it with the server."""

from __future__ import annotations

import os
import signal
import socket
import subprocess
import sys
import time
from pathlib import Path

import httpx


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        port: int = s.getsockname()[1]
        return port


def test_serve_starts_the_scene_on_the_viser_port(tmp_path: Path) -> None:
    port = _free_port()
    env = {k: v for k, v in os.environ.items() if not k.startswith("HEXAPLAN_")}
    proc = subprocess.Popen(
        [
            sys.executable,
            "-m",
            "app.cli",
            "serve",
            "--port",
            str(port),
            "--viser-port",
            "0",
            "--db",
            str(tmp_path / "h.db"),
        ],
        env={**env, "HEXAPLAN_JOB_WORKERS": "1"},
        stdout=subprocess.DEVNULL,
        stderr=subprocess.PIPE,
        start_new_session=True,
    )
    try:
        deadline = time.monotonic() + 30
        while True:
            try:
                r = httpx.get(f"http://127.0.0.1:{port}/api/v1/scene", timeout=1)
                break
            except httpx.TransportError:
                assert proc.poll() is None and time.monotonic() < deadline, "server did not start"
                time.sleep(0.1)
        assert r.status_code == 200
        body = r.json()
        assert body["port"] not in (0, port) and body["url"].startswith("http://127.0.0.1:")
        page = httpx.get(body["url"], timeout=10)
        assert page.status_code == 200 and "<html" in page.text.lower()
    finally:
        proc.send_signal(signal.SIGTERM)
        try:
            code = proc.wait(timeout=20)
        except subprocess.TimeoutExpired:
            os.killpg(proc.pid, signal.SIGKILL)
            proc.wait()
            raise
        finally:
            assert proc.stderr is not None
            proc_err = proc.stderr.read().decode(errors="replace")[-2000:]
            proc.stderr.close()
    assert code in (0, -signal.SIGTERM), proc_err  # uvicorn re-raises the signal
    try:
        httpx.get(body["url"], timeout=2)
    except httpx.TransportError:
        pass
    else:
        raise AssertionError("the 3D scene still answers after the server stopped")
