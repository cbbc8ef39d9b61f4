"""Geometry kernels: exact distances against dense sampling, invariance, golden numbers."""

from __future__ import annotations

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy.spatial.transform import Rotation

from planning.collision import (
    ROD_PAIRS,
    cylinder_cylinder_clearance_mm,
    cylinder_sphere_clearance_mm,
    point_cylinder_clearance_mm,
    point_in_zcylinder,
    point_zcylinder_clearance_mm,
    rod_capsule_gaps_mm,
    segment_hits_zcylinder,
    segment_segment_distance_mm,
    segment_sphere_clearance_mm,
    segment_zcylinder_clearance_mm,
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
