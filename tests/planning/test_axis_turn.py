"""The fragment's cones along a constant-axis rotation use the angle its *axis* turns.

A cylinder fragment is symmetric about its axis (platform z): spun about it, the solid
does not move. Along a slerp about the body-frame axis ``k`` the fragment's axis turns
at ``sin(beta)`` of the rotation rate (``beta`` the angle between ``k`` and platform z),
so as a set it moves at most ``|dp| + rho_f sin(beta) angle``
(:meth:`planning.validity.MotionValidator.check_sampled` ``axis_turn``). These tests hold
the factor to its closed form, the rule to soundness (what it accepts is valid at dense
states) and show what it buys on ``solid_fragment`` (a 15 deg turn about the vertical
axis, beside a sphere).
"""

from __future__ import annotations

import dataclasses
from pathlib import Path

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from app.commands.bench_suite import load_scenario
from planning.planners.base import CommonConfig, Context
from planning.pose import Pose
from planning.validity import margins_ok

SUITE = Path(__file__).resolve().parents[2] / "benchmarks" / "suite"
SOLID = load_scenario(SUITE / "solid_fragment.json").problem


@pytest.mark.parametrize(
    ("axis", "want"),
    [((0, 0, 1), 0.0), ((1, 0, 0), 1.0), ((0, 1, 0), 1.0), ((1, 0, 1), np.sqrt(0.5))],
)
def test_the_axis_turn_is_the_sine_between_the_rotation_axis_and_the_fragment_axis(axis, want):
    start = SOLID.start
    k = np.asarray(axis, dtype=float)
    rel = Rotation.from_rotvec(np.deg2rad(3.0) * k / np.linalg.norm(k)).as_matrix()
    goal = Pose(SOLID.goal.position_mm, start.rotation @ rel)
    ctx = Context(dataclasses.replace(SOLID, goal=goal), CommonConfig())
    assert ctx.axis_turn == pytest.approx(want, abs=1e-9)


def _motions(ctx: Context, rng: np.random.Generator, m: int) -> tuple[np.ndarray, np.ndarray]:
    a = ctx.sample_uniform(rng, m)
    b = a + rng.normal(scale=6.0, size=a.shape)
    b = np.clip(b, ctx.low, ctx.high)
    return a, b


def _dense_ok(ctx: Context, a: np.ndarray, b: np.ndarray, n: int = 401) -> bool:
    f = np.linspace(0.0, 1.0, n)[:, None]
    p, r = ctx.poses(a + f * (b - a))
    return bool(margins_ok(ctx.validator.states.margins(p, r)).all())


def test_solid_fragment_motions_accepted_by_the_axis_rule_are_valid_at_dense_states():
    ctx = Context(SOLID, CommonConfig())
    assert ctx.axis_turn == pytest.approx(0.0, abs=1e-12)  # turns about z only
    full = Context(SOLID, CommonConfig())
    full.axis_turn = None  # type: ignore[assignment]  # the full angle, as before
    rng = np.random.default_rng(3)
    gained = checked = 0
    for _ in range(10):
        a, b = _motions(ctx, rng, 40)
        got = ctx.motions_valid(a, b)
        old = full.motions_valid(a, b)
        assert not (old & ~got).any()  # only ever accepts more
        for i in np.flatnonzero(got & ~old):
            assert _dense_ok(ctx, a[i], b[i])
            gained += 1
        for i in np.flatnonzero(got)[:5]:
            assert _dense_ok(ctx, a[i], b[i])
            checked += 1
    assert gained > 0 and checked > 10
