"""API fixtures (see :mod:`api_support`)."""

from __future__ import annotations

import os
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import pytest
from api_support import Recorder, make_client, paper_case
from fastapi.testclient import TestClient
from pg_support import fresh_database, pg_bin, throwaway_cluster


@pytest.fixture
def paper() -> dict[str, Any]:
    return paper_case()


@pytest.fixture
def api(tmp_path: Path) -> Iterator[tuple[TestClient, Recorder]]:
    client, recorder = make_client(tmp_path)
    with client:
        yield client, recorder


@pytest.fixture(scope="session")
def postgres_server() -> Iterator[str]:
    """A PostgreSQL server URL (see :mod:`pg_support`); skipped if PostgreSQL is not installed."""
    url = os.environ.get("HEXAPLAN_TEST_POSTGRES_URL")
    if url:
        yield url
        return
    bindir = pg_bin()
    if bindir is None:
        pytest.skip("PostgreSQL is not installed (CI installs it: .ci/run)")
    with throwaway_cluster(bindir) as server:
        yield server


@pytest.fixture
def postgres_url(postgres_server: str) -> Iterator[str]:
    with fresh_database(postgres_server) as url:
        yield url
