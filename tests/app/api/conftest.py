"""API fixtures (see :mod:`api_support`)."""

from __future__ import annotations

from collections.abc import Iterator
from pathlib import Path
from typing import Any

import pytest
from api_support import Recorder, make_client, paper_case
from fastapi.testclient import TestClient


@pytest.fixture
def paper() -> dict[str, Any]:
    return paper_case()


@pytest.fixture
def api(tmp_path: Path) -> Iterator[tuple[TestClient, Recorder]]:
    client, recorder = make_client(tmp_path)
    with client:
        yield client, recorder
