"""Helpers of the scene tests: real plans of the paper case, a headless viser client.

A :class:`HeadlessClient` is a plain websocket client speaking viser's protocol:
it connects with the version subprotocol and sends one camera message, which is
what makes the server create a ``ClientHandle`` (and our session). It counts the
websocket frames it receives. The browser test drives the real viser client.
"""

from __future__ import annotations

import json
import threading
import time
from pathlib import Path
from typing import Any

import msgspec
import viser
from viser import _messages
from websockets.sync.client import connect

from app.schemas.case import validate_case
from app.schemas.options import PlanOptions
from app.services.cases import problem_from_case
from app.services.planning import plan_with_options

ROOT = Path(__file__).resolve().parents[3]


def paper_case() -> dict[str, Any]:
    data: dict[str, Any] = json.loads((ROOT / "examples" / "paper_case.json").read_text())
    return data


def make_plan(case: dict[str, Any], **options: Any) -> dict[str, Any]:
    problem = problem_from_case(validate_case(case, reachability=False))
    outcome = plan_with_options(problem, PlanOptions.model_validate(options))
    return json.loads(json.dumps(outcome.data))  # as stored: plain JSON


class HeadlessClient:
    """A viser protocol client without a browser; counts received websocket frames."""

    def __init__(self, port: int) -> None:
        self.ws = connect(
            f"ws://127.0.0.1:{port}",
            subprotocols=[f"viser-v{viser.__version__}"],  # type: ignore[list-item]
        )
        cam = _messages.ViewerCameraMessage(
            wxyz=(1.0, 0.0, 0.0, 0.0),
            position=(1.0, -1.0, 1.0),
            fov=1.0,
            near=0.01,
            far=100.0,
            image_height=600,
            image_width=800,
            look_at=(0.0, 0.0, 0.3),
            up_direction=(0.0, 0.0, 1.0),
        )
        msg = cam.as_serializable_dict()
        msg["type"] = type(cam).__name__
        self.ws.send(msgspec.msgpack.encode(msg))
        self.frames = 0
        self._thread = threading.Thread(target=self._receive, daemon=True)
        self._thread.start()

    def _receive(self) -> None:
        try:
            while True:
                self.ws.recv()
                self.frames += 1
        except Exception:
            return

    def close(self) -> None:
        self.ws.close()
        self._thread.join(timeout=2)


def wait_for(predicate: Any, timeout_s: float = 5.0) -> None:
    deadline = time.monotonic() + timeout_s
    while not predicate():
        if time.monotonic() > deadline:
            raise AssertionError("condition not met in time")
        time.sleep(0.02)
