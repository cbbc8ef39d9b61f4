"""Cylinder-cylinder clearance against an independent exact distance.

The reference is the convex programme ``min |x - y|`` over ``x in A``, ``y in B``, each
solid written as its own convex constraints (axial coordinate in ``[0, L]``, squared
radial distance ``<= r^2``) and solved by SLSQP from several starts: a feasible pair, so
never below the distance, and (the problem being convex) equal to it within the
solver's tolerance. The kernel's ``lower`` must never be above it and never more than
0.01 mm below it (issue 7 section 6); the kernel's ``upper`` must never be below it.
Overlapping pairs are checked for their sign and against the separating-axis figure
the kernel reported before (the same meaning: minus the depth along the best
direction found).
"""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy.optimize import minimize
from scipy.spatial.transform import Rotation

from planning.collision import (
    _DIRECTIONS,
    cylinder_cylinder_clearance_mm,
    cylinder_support_mm,
    point_cylinder_clearance_mm,
)

TOL_MM = 0.01
"""Issue 7 section 6: the figure is within this of the exact distance."""
REF_SLACK_MM = 1e-6
"""The reference's own error (SLSQP's tolerance, constraint slack)."""


def _reference_mm(
    a0: np.ndarray, a1: np.ndarray, ra: float, b0: np.ndarray, b1: np.ndarray, rb: float
) -> float:
    """Distance of two solid cylinders by SLSQP on ``(x, y)`` (0 when they meet)."""

    def cons(e0: np.ndarray, e1: np.ndarray, r: float, sl: slice) -> list[dict[str, object]]:
        u = (e1 - e0) / np.linalg.norm(e1 - e0)
        length = float(np.linalg.norm(e1 - e0))

        def axial(z: np.ndarray) -> float:
            return float((z[sl] - e0) @ u)

        def radial(z: np.ndarray) -> float:
            rel = z[sl] - e0
            return float(r * r - (rel @ rel - (rel @ u) ** 2))

        return [
            {"type": "ineq", "fun": axial},
            {"type": "ineq", "fun": lambda z: length - axial(z)},
            {"type": "ineq", "fun": radial},
        ]

    constraints = cons(a0, a1, ra, slice(0, 3)) + cons(b0, b1, rb, slice(3, 6))
    best = np.inf
    starts = [  # convex: one start suffices; a second guards the solver's stopping
        np.concatenate([0.5 * (a0 + a1), 0.5 * (b0 + b1)]),
        np.concatenate([a0, b0]),
    ]
    for z0 in starts:
        res = minimize(
            lambda z: float(np.sum((z[:3] - z[3:]) ** 2)),
            z0,
            jac=lambda z: np.concatenate([2 * (z[:3] - z[3:]), -2 * (z[:3] - z[3:])]),
            constraints=constraints,
            method="SLSQP",
            options={"ftol": 1e-16, "maxiter": 500},
        )
        z = res.x
        # the solver's point, pulled into the solids exactly (so it is a feasible pair)
        x = _into(z[:3], a0, a1, ra)
        y = _into(z[3:], b0, b1, rb)
        best = min(best, float(np.linalg.norm(x - y)))
    return best


def _into(p: np.ndarray, e0: np.ndarray, e1: np.ndarray, r: float) -> np.ndarray:
    u = (e1 - e0) / np.linalg.norm(e1 - e0)
    rel = p - e0
    s = float(np.clip(rel @ u, 0.0, np.linalg.norm(e1 - e0)))
    radial = rel - (rel @ u) * u
    rho = float(np.linalg.norm(radial))
    return np.asarray(e0 + s * u + (radial * min(1.0, r / rho) if rho > 0 else 0.0))


def _overlap_witness(a0, a1, ra, b0, b1, rb) -> bool:  # type: ignore[no-untyped-def]
    """Some sampled point of A lies inside B (a proof of overlap)."""
    rng = np.random.default_rng(0)
    u = (a1 - a0) / np.linalg.norm(a1 - a0)
    e = np.cross(u, [1.0, 0.0, 0.0] if abs(u[0]) < 0.9 else [0.0, 1.0, 0.0])
    e /= np.linalg.norm(e)
    f = np.cross(u, e)
    s, rho, th = rng.random(20000), np.sqrt(rng.random(20000)) * ra, rng.random(20000) * 6.3
    pts = (
        a0
        + s[:, None] * (a1 - a0)
        + rho[:, None] * (np.cos(th)[:, None] * e + np.sin(th)[:, None] * f)
    )
    return bool(np.any(point_cylinder_clearance_mm(pts, b0, b1, rb) < 0.0))


def _sat_mm(a0, a1, ra, b0, b1, rb) -> float:  # type: ignore[no-untyped-def]
    """The former overlap figure: the best separation over the axes, their cross
    product and the 96 fixed directions (independently of the kernel)."""
    ua, ub = a1 - a0, b1 - b0
    cr = np.cross(ua, ub)
    d = np.concatenate([np.stack([ua, -ua, ub, -ub, cr, -cr]), _DIRECTIONS])
    n = np.linalg.norm(d, axis=1)
    d = d[n > 1e-9] / n[n > 1e-9, None]
    sep = -(cylinder_support_mm(b0, b1, rb, -d) + cylinder_support_mm(a0, a1, ra, d))
    return float(np.max(sep))


def _random_pairs(rng: np.random.Generator, n: int) -> list[tuple]:  # type: ignore[type-arg]
    """Pairs of the kinds that matter: tilted near an end face, side by side, parallel,
    coaxial, crossing, touching, rim to rim; about a third overlapping."""
    out = []
    b0, b1 = np.array([0.0, 0.0, 600.0]), np.array([0.0, 0.0, 700.0])
    for i in range(n):
        kind = i % 6
        ra, rb = rng.uniform(3.0, 15.0), rng.uniform(3.0, 15.0)
        length = rng.uniform(10.0, 80.0)
        if kind == 0:  # tilted fragment under the bone's end face (docking)
            tilt = rng.uniform(0.0, 45.0)
            rot = Rotation.from_euler("zx", [rng.uniform(0, 360), tilt], degrees=True)
            top = np.array([*rng.uniform(-2.0 * rb, 2.0 * rb, 2), 600.0 - rng.uniform(-2.0, 3.0)])
            axis = rot.apply([0.0, 0.0, -1.0])
        elif kind == 1:  # side by side, axes nearly parallel (bayonet)
            rot = Rotation.from_rotvec(rng.normal(0.0, 0.15, 3))
            off = ra + rb + rng.uniform(-1.0, 3.0)
            ang = rng.uniform(0, 2 * np.pi)
            top = np.array([off * np.cos(ang), off * np.sin(ang), rng.uniform(590.0, 640.0)])
            axis = rot.apply([0.0, 0.0, -1.0])
        elif kind == 2:  # exactly parallel
            off = rng.uniform(0.0, ra + rb + 3.0)
            ang = rng.uniform(0, 2 * np.pi)
            top = np.array([off * np.cos(ang), off * np.sin(ang), rng.uniform(595.0, 610.0)])
            axis = np.array([0.0, 0.0, -1.0])
        elif kind == 3:  # coaxial, end to end (touching, apart or overlapping)
            top = np.array([0.0, 0.0, 600.0 - rng.choice([0.0, rng.uniform(-2.0, 2.0)])])
            axis = np.array([0.0, 0.0, -1.0])
        elif kind == 4:  # crossing at any angle, near the side
            axis = Rotation.random(random_state=rng.integers(1 << 31)).apply([0, 0, 1.0])
            top = np.array([ra + rb + rng.uniform(-2.0, 4.0), 0.0, rng.uniform(600.0, 700.0)])
            top = top - 0.5 * length * axis
        else:  # rim to rim: the fragment's top rim near the bone's bottom rim
            tilt = rng.uniform(0.0, 60.0)
            rot = Rotation.from_euler("zx", [rng.uniform(0, 360), tilt], degrees=True)
            ang = rng.uniform(0, 2 * np.pi)
            rr = rb + ra * rng.uniform(0.3, 1.2)
            top = np.array([rr * np.cos(ang), rr * np.sin(ang), 600.0 - rng.uniform(-1.0, 2.0)])
            axis = rot.apply([0.0, 0.0, -1.0])
        out.append((top, top + length * axis, ra, b0, b1, rb))
    return out


PAIRS = _random_pairs(np.random.default_rng(7), 210)


def test_random_pairs_match_the_exact_distance_within_0p01_mm() -> None:
    apart = 0
    for i, (p0, p1, ra, b0, b1, rb) in enumerate(PAIRS):
        lo, up = cylinder_cylinder_clearance_mm(p0[None], p1[None], ra, b0, b1, rb)
        ref = _reference_mm(p0, p1, ra, b0, b1, rb)
        assert up[0] >= ref - REF_SLACK_MM, (i, up[0], ref)  # an upper bound
        if ref > 1e-6:  # apart: exact within the tolerance, never above
            apart += 1
            assert lo[0] <= ref + REF_SLACK_MM, (i, lo[0], ref)
            assert lo[0] >= ref - TOL_MM, (i, lo[0], ref)
        else:  # touching or overlapping: never positive
            assert lo[0] <= REF_SLACK_MM, (i, lo[0])
    assert apart >= 90


def test_batched_call_equals_single_calls() -> None:
    by_radius: dict[tuple[float, float], list[int]] = {}
    for i, p in enumerate(PAIRS[:60]):
        by_radius.setdefault((p[2], p[5]), []).append(i)
    # one batch per radius pair: every row is as computed alone
    for (ra, rb), idx in by_radius.items():
        a0 = np.array([PAIRS[i][0] for i in idx])
        a1 = np.array([PAIRS[i][1] for i in idx])
        lo, up = cylinder_cylinder_clearance_mm(a0, a1, ra, PAIRS[idx[0]][3], PAIRS[idx[0]][4], rb)
        for k, i in enumerate(idx):
            l1, u1 = cylinder_cylinder_clearance_mm(
                a0[k : k + 1], a1[k : k + 1], ra, *PAIRS[i][3:5], rb
            )
            assert lo[k] == l1[0] and up[k] == u1[0]


def test_overlapping_pairs_keep_their_sign_and_the_former_figure() -> None:
    checked = 0
    for p0, p1, ra, b0, b1, rb in PAIRS:
        if not _overlap_witness(p0, p1, ra, b0, b1, rb):
            continue
        checked += 1
        lo, up = cylinder_cylinder_clearance_mm(p0[None], p1[None], ra, b0, b1, rb)
        assert lo[0] < 0.0 and up[0] >= 0.0
        # at least as tight as before (up to rounding: sqrt(1 - (d.u)^2) near an axis, ~1e-7)
        assert lo[0] >= _sat_mm(p0, p1, ra, b0, b1, rb) - 1e-6
    assert checked >= 40


def test_golden_closed_forms() -> None:
    b0, b1 = np.array([0.0, 0.0, 0.0]), np.array([0.0, 0.0, 100.0])
    cases = [
        # parallel, offset across and along: the difference body is a cylinder
        (([[25.0, 0.0, -50.0]], [[25.0, 0.0, -3.0]], 10.0, 12.0), np.hypot(3.0, 3.0)),
        # coaxial end to end, 2 mm apart; touching; 4 mm overlap
        (([[0.0, 0.0, -60.0]], [[0.0, 0.0, -2.0]], 12.0, 12.0), 2.0),
        (([[0.0, 0.0, -60.0]], [[0.0, 0.0, 0.0]], 12.0, 12.0), 0.0),
        (([[0.0, 0.0, -60.0]], [[0.0, 0.0, 4.0]], 12.0, 12.0), -4.0),
        # side by side, parallel, overlapping by 1 mm across
        (([[21.0, 0.0, 10.0]], [[21.0, 0.0, 60.0]], 10.0, 12.0), -1.0),
        # crossing at right angles beside the side: the common normal
        (([[30.0, -40.0, 50.0]], [[30.0, 40.0, 50.0]], 5.0, 12.0), 13.0),
    ]
    for (a0, a1, ra, rb), want in cases:
        lo, up = cylinder_cylinder_clearance_mm(a0, a1, ra, b0, b1, rb)
        assert lo[0] == pytest.approx(want, abs=1e-9)
        assert up[0] >= max(want, 0.0) - 1e-9


def test_tilted_rim_under_an_end_face() -> None:
    # fragment r 10 tilted 0.405 deg under the bone's face: its highest rim point is
    # 0.869669 mm below the face (a case where a GJK dual read 0.926 mm)
    a0 = np.array([[0.0, 0.0, 599.0595981296638]])
    a1 = np.array([[0.0, 0.42439781235679175, 539.0610990942973]])
    lo, up = cylinder_cylinder_clearance_mm(a0, a1, 10.0, [0, 0, 600.0], [0, 0, 700.0], 12.0)
    u = (a1[0] - a0[0]) / np.linalg.norm(a1[0] - a0[0])
    want = 600.0 - (a0[0, 2] + 10.0 * np.sqrt(1.0 - u[2] ** 2))
    assert lo[0] == pytest.approx(want, abs=1e-9) and up[0] == pytest.approx(want, abs=1e-9)


coord = st.floats(-30.0, 30.0, allow_nan=False)
vec = st.tuples(coord, coord, coord).map(np.array)


@settings(max_examples=60, deadline=None)
@given(vec, vec, st.floats(1.0, 15.0), vec, vec, st.floats(1.0, 15.0))
def test_hypothesis_pairs_within_0p01_mm(a0, da, ra, b0, db, rb):  # type: ignore[no-untyped-def]
    da = da if np.linalg.norm(da) > 1 else da + np.array([0, 0, 5.0])
    db = db if np.linalg.norm(db) > 1 else db + np.array([5.0, 0, 0])
    a1, b1 = a0 + da, b0 + db
    lo, up = cylinder_cylinder_clearance_mm(a0[None], a1[None], ra, b0[None], b1[None], rb)
    ref = _reference_mm(a0, a1, ra, b0, b1, rb)
    assert up[0] >= ref - REF_SLACK_MM
    if ref > 1e-6:
        assert ref - TOL_MM <= lo[0] <= ref + REF_SLACK_MM
    else:
        assert lo[0] <= REF_SLACK_MM
