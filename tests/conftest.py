from __future__ import annotations

import os
from pathlib import Path

import pytest
from hypothesis import HealthCheck, settings

import app  # noqa: F401  (one BLAS thread per process, set before numpy is imported)

ROOT = Path(__file__).resolve().parents[1]

# Seeded, reproducible property tests: same examples on every run and in CI.
settings.register_profile(
    "hexaplan",
    derandomize=True,
    deadline=None,
    max_examples=200,
    suppress_health_check=[HealthCheck.too_slow],
)
settings.load_profile(os.environ.get("HYPOTHESIS_PROFILE", "hexaplan"))


@pytest.fixture
def paper_case_path() -> Path:
    return ROOT / "examples" / "paper_case.json"
