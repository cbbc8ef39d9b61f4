"""Geometry kernels: exact distances against dense sampling, invariance, golden numbers."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy.spatial.transform import Rotation

from planning.collision import (
    ROD_PAIRS,
    capsule_cylinder_clearance_mm,
    capsule_sphere_clearance_mm,
    cylinder_cylinder_clearance_mm,
    cylinder_sphere_clearance_mm,
    point_cylinder_clearance_mm,
    point_in_zcylinder,
    point_torus_clearance_mm,
    point_zcylinder_clearance_mm,
    ring_sagitta_mm,
    rod_capsule_gaps_mm,
    segment_convex_minimum_mm,
    segment_hits_zcylinder,
    segment_segment_distance_mm,
    segment_sphere_clearance_mm,
    segment_zcylinder_clearance_mm,
    torus_cylinder_clearance_mm,
)

coord = st.floats(-50.0, 50.0, allow_nan=False)
vec = st.tuples(coord, coord, coord).map(np.array)
radius = st.floats(0.5, 20.0)


def _dense(a: np.ndarray, b: np.ndarray, n: int = 20001) -> np.ndarray:
    t = np.linspace(0.0, 1.0, n)[:, None]
    return a + t * (b - a)


@settings(max_examples=60, deadline=None)
@given(vec, vec, vec, radius)
def test_segment_sphere_distance_equals_dense_minimum(a, b, c, r):
    exact = segment_sphere_clearance_mm(a[None], b[None], c[None], [r])[0, 0]
    pts = _dense(a, b)
    dense = np.min(np.linalg.norm(pts - c, axis=1)) - r
    step = np.linalg.norm(b - a) / 20000
    assert exact <= dense + 1e-9
    assert dense - exact <= step / 2 + 1e-9


@settings(max_examples=60, deadline=None)
@given(vec, vec, st.tuples(coord, coord).map(np.array), radius, coord, st.floats(1.0, 60.0))
def test_segment_zcylinder_exact_test_and_distance_match_dense(a, b, cxy, r, z0, h):
    zmin, zmax = z0, z0 + h
    pts = _dense(a, b)
    dense_hit = bool(point_in_zcylinder(pts, cxy, r, zmin, zmax).any())
    hit = bool(segment_hits_zcylinder(a[None], b[None], cxy, r, zmin, zmax)[0])
    sd = point_zcylinder_clearance_mm(pts, cxy, r, zmin, zmax)
    exact = segment_zcylinder_clearance_mm(a[None], b[None], cxy, r, zmin, zmax)[0]
    step = np.linalg.norm(b - a) / 20000
    assert exact <= sd.min() + 1e-7
    assert sd.min() - exact <= step + 1e-7
    if dense_hit:
        assert hit
    if hit and not dense_hit:  # only a sliver thinner than the sampling can hide
        assert exact > -step - 1e-7


def test_point_zcylinder_golden():
    c = point_zcylinder_clearance_mm(
        [[0, 0, 5], [13, 0, 5], [0, 0, 12], [13, 0, 14], [9, 0, 5]], [0, 0], 10.0, 0.0, 10.0
    )
    np.testing.assert_allclose(c, [-5.0, 3.0, 2.0, 5.0, -1.0])
    assert point_in_zcylinder([[0, 0, 0], [0, 0, 5]], [0, 0], 1.0, 0.0, 10.0).tolist() == [
        False,
        True,
    ]


@settings(max_examples=60, deadline=None)
@given(vec, vec, vec, vec)
def test_segment_segment_distance_matches_dense(p0, p1, q0, q1):
    exact = segment_segment_distance_mm(p0, p1, q0, q1)
    a = _dense(p0, p1, 401)
    b = _dense(q0, q1, 401)
    d = np.min(np.linalg.norm(a[:, None, :] - b[None, :, :], axis=2))
    step = (np.linalg.norm(p1 - p0) + np.linalg.norm(q1 - q0)) / 400
    assert exact <= d + 1e-9
    assert d - exact <= step + 1e-9


def test_rod_gaps_fast_kernel_equals_generic():
    rng = np.random.default_rng(1)
    base = rng.normal(0, 200, (6, 3))
    plat = rng.normal(0, 200, (50, 6, 3)) + np.array([0, 0, 600])
    fast = rod_capsule_gaps_mm(base, plat, 20.0)
    i, j = ROD_PAIRS.T
    slow = segment_segment_distance_mm(base[None, i], plat[:, i], base[None, j], plat[:, j]) - 20
    np.testing.assert_allclose(fast, slow, atol=1e-8)


def _cyl_points(e0, e1, r, n=40000, rng=None):
    """Points filling a solid cylinder (surface-heavy)."""
    rng = rng or np.random.default_rng(0)
    u = (e1 - e0) / np.linalg.norm(e1 - e0)
    h = np.cross(u, [1.0, 0, 0] if abs(u[0]) < 0.9 else [0, 1.0, 0])
    h /= np.linalg.norm(h)
    w = np.cross(u, h)
    s = rng.uniform(0, 1, n)
    th = rng.uniform(0, 2 * np.pi, n)
    rho = r * np.sqrt(rng.uniform(0, 1, n))
    rho[: n // 2] = r  # side surface
    s[n // 2 : 3 * n // 4] = rng.integers(0, 2, n // 4)  # end discs
    return (
        e0
        + s[:, None] * (e1 - e0)
        + rho[:, None] * (np.cos(th)[:, None] * h + np.sin(th)[:, None] * w)
    )


@settings(max_examples=40, deadline=None)
@given(vec, vec, radius, vec, radius)
def test_cylinder_sphere_clearance_is_exact(e0, d, r, c, rs):
    if np.linalg.norm(d) < 1.0:
        d = d + np.array([0.0, 0.0, 5.0])
    e1 = e0 + d
    cl = cylinder_sphere_clearance_mm(e0[None], e1[None], r, c[None], [rs])[0, 0]
    sd = point_cylinder_clearance_mm(c, e0, e1, r)
    assert np.isclose(cl, sd - rs)
    pts = _cyl_points(e0, e1, r)
    if sd > 0:  # outside: the distance is attained by a point of the cylinder
        assert np.min(np.linalg.norm(pts - c, axis=1)) >= sd - 1e-9


def test_cylinder_cylinder_bracket_golden():
    # parallel side by side: axes 30 apart, radii 10 and 5 -> clearance 15
    lo, up = cylinder_cylinder_clearance_mm(
        [[0, 0, 0]], [[0, 0, 50]], 10.0, [30, 0, 10], [30, 0, 40], 5.0
    )
    assert np.isclose(lo[0], 15.0, atol=1e-9) and up[0] >= 15.0 - 1e-9
    # end to end, touching faces (docking)
    lo, up = cylinder_cylinder_clearance_mm(
        [[0, 0, -60]], [[0, 0, 0]], 12.0, [0, 0, 0], [0, 0, 100], 12.0
    )
    assert abs(lo[0]) < 1e-9 and up[0] < 1e-6
    # overlapping by 4 along z
    lo, _ = cylinder_cylinder_clearance_mm(
        [[0, 0, -60]], [[0, 0, 4]], 12.0, [0, 0, 0], [0, 0, 100], 12.0
    )
    assert np.isclose(lo[0], -4.0, atol=1e-9)


@settings(max_examples=40, deadline=None)
@given(vec, vec, radius, vec, vec, radius)
def test_cylinder_cylinder_bracket_contains_sampled_distance(a0, da, ra, b0, db, rb):
    da = da if np.linalg.norm(da) > 1 else da + np.array([0, 0, 5.0])
    db = db if np.linalg.norm(db) > 1 else db + np.array([5.0, 0, 0])
    a1, b1 = a0 + da, b0 + db
    lo, up = cylinder_cylinder_clearance_mm(a0[None], a1[None], ra, b0[None], b1[None], rb)
    pa = _cyl_points(a0, a1, ra, 4000)
    # distance from sampled points of A to the exact solid B (upper bound on the distance)
    d_sample = np.min(np.maximum(point_cylinder_clearance_mm(pa, b0, b1, rb), 0.0))
    assert lo[0] <= d_sample + 1e-7  # never overstated
    assert lo[0] <= up[0] + 1e-7


@settings(max_examples=40, deadline=None)
@given(vec, vec, radius, vec, vec, radius, st.floats(-5.0, 40.0))
def test_cylinder_cylinder_early_exit_keeps_a_lower_bound(a0, da, ra, b0, db, rb, refine):
    da = da if np.linalg.norm(da) > 1 else da + np.array([0, 0, 5.0])
    db = db if np.linalg.norm(db) > 1 else db + np.array([5.0, 0, 0])
    a1, b1 = a0 + da, b0 + db
    lo, up = cylinder_cylinder_clearance_mm(
        a0[None], a1[None], ra, b0[None], b1[None], rb, refine_below_mm=refine
    )
    full_lo, full_up = cylinder_cylinder_clearance_mm(
        a0[None], a1[None], ra, b0[None], b1[None], rb
    )
    pa = _cyl_points(a0, a1, ra, 4000)
    d_sample = np.min(np.maximum(point_cylinder_clearance_mm(pa, b0, b1, rb), 0.0))
    assert lo[0] <= d_sample + 1e-7  # never overstated
    assert lo[0] <= up[0] + 1e-7
    assert up[0] >= full_lo[0] - 1e-7  # an upper bound of the distance
    if lo[0] < refine:  # refined: exactly the full bracket
        assert lo[0] == full_lo[0] and up[0] == full_up[0]


def test_cylinder_cylinder_early_exit_far_pair():
    # parallel side by side: axes 30 apart, radii 10 and 5 -> clearance 15 (the axes' bound)
    args = ([[0, 0, 0]], [[0, 0, 50]], 10.0, [30, 0, 10], [30, 0, 40], 5.0)
    lo, up = cylinder_cylinder_clearance_mm(*args, refine_below_mm=10.0)
    assert np.isclose(lo[0], 15.0, atol=1e-9) and np.isclose(up[0], 30.0)
    lo, up = cylinder_cylinder_clearance_mm(*args, refine_below_mm=20.0)
    assert np.isclose(lo[0], 15.0, atol=1e-9) and up[0] < 30.0 - 1.0


@settings(max_examples=40, deadline=None)
@given(vec, vec, radius, vec, vec, radius, st.integers(0, 10_000), vec)
def test_clearances_invariant_under_rigid_motion(a0, da, ra, b0, db, rb, seed, shift):
    da = da if np.linalg.norm(da) > 1 else da + np.array([0, 0, 5.0])
    db = db if np.linalg.norm(db) > 1 else db + np.array([5.0, 0, 0])
    rot = Rotation.random(random_state=seed).as_matrix()

    def move(x):
        return np.asarray(x) @ rot.T + shift

    a1, b1 = a0 + da, b0 + db
    cs = cylinder_sphere_clearance_mm(a0[None], a1[None], ra, b0[None], [rb])
    cs2 = cylinder_sphere_clearance_mm(move(a0)[None], move(a1)[None], ra, move(b0)[None], [rb])
    np.testing.assert_allclose(cs, cs2, atol=1e-8)
    ss = segment_sphere_clearance_mm(a0[None], a1[None], b0[None], [rb])
    ss2 = segment_sphere_clearance_mm(move(a0)[None], move(a1)[None], move(b0)[None], [rb])
    np.testing.assert_allclose(ss, ss2, atol=1e-8)
    dd = segment_segment_distance_mm(a0, a1, b0, b1)
    dd2 = segment_segment_distance_mm(move(a0), move(a1), move(b0), move(b1))
    np.testing.assert_allclose(dd, dd2, atol=1e-8)


# ------------------------------------------------------- rods and rings vs obstacles


@settings(max_examples=60, deadline=None)
@given(vec, vec, vec, radius, radius)
def test_capsule_sphere_clearance_is_segment_distance_minus_both_radii(a, b, c, rc, rs):
    got = capsule_sphere_clearance_mm(a, b, rc, c[None], [rs])[0]
    pts = _dense(a, b)
    dense = np.min(np.linalg.norm(pts - c, axis=1)) - rc - rs
    step = np.linalg.norm(b - a) / 20000
    assert dense - step - 1e-9 <= got <= dense + 1e-9


@settings(max_examples=60, deadline=None)
@given(vec, vec, vec, vec, radius, st.floats(0.0, 10.0))
def test_capsule_cylinder_clearance_is_tight_and_never_above_the_truth(a, b, e0, e1, rc, cap):
    """Exact to 1e-7 mm against a dense scan of the segment (convex sdf, golden section)."""
    if np.linalg.norm(e1 - e0) < 1e-3:
        return
    got = capsule_cylinder_clearance_mm(a[None], b[None], cap, e0, e1, rc)[0]
    dense = np.min(point_cylinder_clearance_mm(_dense(a, b), e0, e1, rc)) - cap
    step = np.linalg.norm(b - a) / 20000
    # the dense value is an upper bound of the true minimum, at most step/2 above it
    assert dense - step / 2 - 1e-7 <= got <= dense + 1e-9
    # the cheap bound (no refinement) is a lower bound of the same clearance
    cheap = capsule_cylinder_clearance_mm(a[None], b[None], cap, e0, e1, rc, -np.inf)[0]
    assert cheap <= got + 1e-7
    assert (got < 0) == (dense - step / 2 < 0) or abs(dense) < step


def test_segment_convex_minimum_bound_is_rigorous_for_a_kink():
    """|x| along a segment through 0: the minimum 0 is hit, never overstated."""
    a = np.array([[-3.0, 0.0, 0.0], [1.0, 2.0, 0.0]])
    b = np.array([[7.0, 0.0, 0.0], [1.0, 5.0, 0.0]])
    got = segment_convex_minimum_mm(a, b, lambda p: np.linalg.norm(p, axis=1))
    assert -1e-8 <= got[0] <= 0.0
    assert np.sqrt(5.0) - 1e-8 <= got[1] <= np.sqrt(5.0)


@settings(max_examples=50, deadline=None)
@given(vec, st.floats(10.0, 60.0), st.floats(0.5, 8.0))
def test_point_torus_distance_is_exact(q, ring, tube):
    rot = Rotation.from_rotvec(q / 40.0).as_matrix()
    center = np.array([3.0, -2.0, 1.0])
    got = point_torus_clearance_mm(q, center, rot[:, 2], ring, tube)
    th = np.linspace(0.0, 2 * np.pi, 50001)
    circle = center + ring * (np.cos(th)[:, None] * rot[:, 0] + np.sin(th)[:, None] * rot[:, 1])
    dense = np.min(np.linalg.norm(circle - q, axis=1)) - tube
    assert dense - ring * (2 * np.pi / 50000) <= got <= dense + 1e-9


@settings(max_examples=30, deadline=None)
@given(vec, vec, vec, st.floats(20.0, 150.0), st.floats(1.0, 8.0), radius)
def test_torus_cylinder_bound_is_below_the_truth_within_two_sagittas(c, e0, e1, ring, tube, rc):
    if np.linalg.norm(e1 - e0) < 1e-3:
        return
    rot = Rotation.from_rotvec(c / 30.0).as_matrix()
    got = torus_cylinder_clearance_mm(c[None], rot[:, 0], rot[:, 1], ring, tube, e0, e1, rc)[0]
    th = np.linspace(0.0, 2 * np.pi, 40001)
    circle = c + ring * (np.cos(th)[:, None] * rot[:, 0] + np.sin(th)[:, None] * rot[:, 1])
    dense = np.min(point_cylinder_clearance_mm(circle, e0, e1, rc)) - tube
    arc = ring * 2 * np.pi / 40000
    assert got <= dense + 1e-9
    assert got >= dense - arc / 2 - 2 * ring_sagitta_mm(ring) - 1e-7


def test_ring_sagitta_golden():
    assert ring_sagitta_mm(150.0) == pytest.approx(150.0 * (1 - np.cos(np.pi / 64)))
    assert ring_sagitta_mm(150.0) < 0.19
