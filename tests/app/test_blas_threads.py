"""Importing ``app`` sets one BLAS thread per process unless the environment says otherwise."""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

from app import BLAS_THREAD_VARIABLES

ROOT = Path(__file__).resolve().parents[2]
PROBE = "import app, os, numpy; print(' '.join(os.environ[n] for n in app.BLAS_THREAD_VARIABLES))"


def _run(env: dict[str, str]) -> str:
    out = subprocess.run(
        [sys.executable, "-c", PROBE], env=env, cwd=ROOT, capture_output=True, text=True, check=True
    )
    return out.stdout.strip()


def test_one_blas_thread_by_default_and_the_environment_wins():
    base = {k: v for k, v in os.environ.items() if k not in BLAS_THREAD_VARIABLES}
    assert _run(base) == "1 1 1"
    assert _run({**base, "OPENBLAS_NUM_THREADS": "3"}) == "3 1 1"


def test_the_cli_imports_app_before_numpy():
    """The ``hexaplan`` entry point is ``app.cli:main``: the package ``app`` (and so the
    thread setting) is imported before any module of it that imports numpy."""
    import importlib.metadata

    eps = importlib.metadata.entry_points(group="console_scripts")
    (ep,) = [e for e in eps if e.name == "hexaplan"]
    assert ep.value.split(":")[0].split(".")[0] == "app"
    src = (ROOT / "app" / "__init__.py").read_text(encoding="utf-8")
    assert "import numpy" not in src and "from planning" not in src
