"""Fixtures of the scene tests (helpers in :mod:`scene_support`)."""

from __future__ import annotations

from collections.abc import Iterator
from typing import Any

import pytest
from scene_support import HeadlessClient, make_plan, paper_case, wait_for

from app.scene.server import SceneServer
from app.scene.source import MemoryPlanSource, StoredPlan


@pytest.fixture(scope="session")
def robot_plan() -> dict[str, Any]:
    """The paper case, seed 0, certified robot trajectory, with the planner's tree."""
    return make_plan(paper_case(), seed=0, schedule="robot", edges=True)


@pytest.fixture(scope="session")
def fixator_plan() -> dict[str, Any]:
    """The paper case, seed 0, with the strut-by-strut fixator prescription."""
    return make_plan(paper_case(), seed=0, schedule="fixator")


@pytest.fixture
def source(robot_plan: dict[str, Any]) -> MemoryPlanSource:
    src = MemoryPlanSource()
    src.add(StoredPlan("robotplan0000", "paper0000", paper_case(), robot_plan))
    return src


@pytest.fixture
def scene_server(source: MemoryPlanSource) -> Iterator[SceneServer]:
    server = SceneServer(source, host="127.0.0.1", port=0)
    try:
        yield server
    finally:
        server.stop()


@pytest.fixture
def headless(scene_server: SceneServer) -> Iterator[Any]:
    """``connect()`` -> (client, session) once the session is built; all closed after."""
    clients: list[HeadlessClient] = []

    def connect_one() -> tuple[HeadlessClient, Any]:
        before = set(scene_server.sessions)
        client = HeadlessClient(scene_server.port)
        clients.append(client)
        wait_for(lambda: set(scene_server.sessions) - before)
        (cid,) = set(scene_server.sessions) - before
        return client, scene_server.sessions[cid]

    yield connect_one
    for c in clients:
        c.close()
