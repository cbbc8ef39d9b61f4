"""Shared pieces of the near-contact motion-check tests on ``sixdof_tilt``.

The fragment (radius 10 mm, the chart weight) turns about x while its top rim slides
along the bone's end face: :func:`on_curve` gives such configurations a stated depth
under the contact curve, :func:`dense_ok` checks a chart line at dense samples, and
:func:`count_margin_calls` counts the validator's batches of states.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from app.commands.bench_suite import load_scenario
from planning.planners.base import Context
from planning.validity import margins_ok

SUITE = Path(__file__).resolve().parents[2] / "benchmarks" / "suite"
PROBLEM = load_scenario(SUITE / "sixdof_tilt.json").problem
R_MM = 10.0  # the fragment radius, the chart weight
TILT0 = np.deg2rad(40.0)  # the start tilt about x


def on_curve(u_mm: np.ndarray, below_mm: float, y_mm: float = 0.0) -> np.ndarray:
    """``(N, 6)`` configurations turning about x with the rim point ``below_mm`` under
    the end face: tilt ``u / r``, height ``z = -r sin(u / r) - below`` over the face."""
    u = np.asarray(u_mm, dtype=float)
    z = 600.0 - R_MM * np.sin(u / R_MM) - below_mm
    out = np.zeros((u.size, 6))
    out[:, 1] = y_mm
    out[:, 2] = z
    out[:, 3] = u - R_MM * TILT0
    return out


def dense_ok(ctx: Context, a: np.ndarray, b: np.ndarray, n: int = 401) -> bool:
    """Every one of ``n`` evenly spaced states of the chart line ``a -> b`` is valid."""
    f = np.linspace(0.0, 1.0, n)[:, None]
    p, r = ctx.poses(a + f * (b - a))
    return bool(margins_ok(ctx.validator.states.margins(p, r)).all())


def count_margin_calls(ctx: Context) -> list[int]:
    """Count the batches of states ``ctx``'s validator evaluates from now on: the
    returned one-element list holds the count."""
    count = [0]
    margins = ctx.validator.states.margins

    def counted(p: np.ndarray, r: np.ndarray) -> np.ndarray:
        count[0] += 1
        return margins(p, r)

    ctx.validator.states.margins = counted  # type: ignore[method-assign]
    return count
