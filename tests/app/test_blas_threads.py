"""Importing ``app`` sets one BLAS thread per process unless the environment sets a count."""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import pytest

from app import BLAS_THREAD_VARIABLES

ROOT = Path(__file__).resolve().parents[2]
PROBE = """
import ctypes, os, sys
import {first}
import numpy
libs = [l.split()[-1] for l in open("/proc/self/maps") if "openblas" in l.lower()]
get = "scipy_openblas_get_num_threads64_"
threads = getattr(ctypes.CDLL(libs[0]), get, None) if libs else None
env = " ".join(os.environ.get(n, "-") for n in {names!r})
print(threads() if threads is not None else "?", env)
"""


def _run(env: dict[str, str], first: str = "app") -> tuple[str, str]:
    code = PROBE.format(first=first, names=BLAS_THREAD_VARIABLES)
    out = subprocess.run(
        [sys.executable, "-c", code], env=env, cwd=ROOT, capture_output=True, text=True, check=True
    ).stdout.split(" ", 1)
    return out[0], out[1].strip()


def _clean() -> dict[str, str]:
    return {k: v for k, v in os.environ.items() if k not in BLAS_THREAD_VARIABLES}


def test_one_blas_thread_by_default():
    threads, env = _run(_clean())
    assert env == "1 1 1"
    if threads == "?":
        pytest.skip("numpy's BLAS is not the bundled OpenBLAS: its thread count is not probed")
    assert threads == "1"  # numpy's BLAS really runs one thread


def test_the_environment_wins_when_it_sets_any_count():
    _, env = _run({**_clean(), "OMP_NUM_THREADS": "2"})
    assert env == "- 2 -"  # nothing set beside it (OpenBLAS would prefer its own variable)
    _, env = _run({**_clean(), "OPENBLAS_NUM_THREADS": "2"})
    assert env == "2 - -"


def test_importing_the_cli_sets_the_count_before_numpy_loads():
    """``hexaplan`` is ``app.cli:main``: importing ``app.cli`` imports ``app`` first, so the
    thread count is set before numpy's BLAS starts."""
    threads, env = _run(_clean(), first="app.cli")
    assert env == "1 1 1"
    if threads != "?":
        assert threads == "1"
