"""Schemathesis over the OpenAPI document against a running ``hexaplan serve``.

Every default check but one must pass: no 5xx, every status documented, responses
and headers as documented, schema-violating requests refused. Left out:
``positive_data_acceptance`` — a case that fits the JSON Schema can still be
refused with 422 for what a schema cannot say (a start pose the rods cannot
reach, ``high_mm`` not above ``low_mm``, integers written as ``1.0`` under strict
types).
"""

from __future__ import annotations

import shutil
import subprocess
from pathlib import Path

import pytest
from api_support import TOKEN, free_port, serve


def test_schemathesis_finds_no_5xx_and_no_undocumented_status(tmp_path: Path) -> None:
    cli = shutil.which("schemathesis")
    if cli is None:  # pragma: no cover - the test extra installs it
        pytest.fail("schemathesis is not installed (pip install -e '.[test]')")
    port = free_port()
    limits = {  # jobs the fuzzer queues stay small: one worker, short budget
        "HEXAPLAN_QUEUE_MAX": "10000",
        "HEXAPLAN_PLAN_TIME_BUDGET_S": "5",
        "HEXAPLAN_MAX_REPETITIONS": "1",
    }
    with serve(tmp_path / "fuzz.db", port, env=limits):
        run = subprocess.run(
            [
                cli,
                "run",
                f"http://127.0.0.1:{port}/openapi.json",
                "--max-examples",
                "20",
                "--seed",
                "1",
                "--workers",
                "1",
                "-H",
                f"Authorization: Bearer {TOKEN}",
                "--exclude-checks",
                "positive_data_acceptance",
                "--no-color",
            ],
            capture_output=True,
            text=True,
            timeout=400,
            cwd=tmp_path,
        )
    assert run.returncode == 0, run.stdout[-6000:]
