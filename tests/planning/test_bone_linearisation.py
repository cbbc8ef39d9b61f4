"""The fragment-bone clearance's closest direction and point, and its tangent.

The contact optimisation's central differences take the fragment's bone clearance at a
probe from the tangent at its sample
(:func:`planning.collision.cylinder_cylinder_clearance_tangent_mm`,
:meth:`planning.validity.StateValidator.margins_for_gradient`) instead of a bracket of
its own. These tests hold what that rests on: the tangent function returns the bracket's
values bit for bit; where the bracket is tight its direction and point are the closest
pair's (the point on the first cylinder, the distance along the direction the bound), and
the tangent's derivative under a rigid motion equals the finite difference of the exact
bracket wherever the latter is smooth; elsewhere (the axes bound, a loose bracket) it has
the slope of that bound; overlaps have none; and the validator's margins are unchanged,
the probes' differing only in the bone columns and matching their slope.
"""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy.spatial.transform import Rotation

from planning.collision import (
    WITNESS_TIGHT_MM,
    cylinder_cylinder_clearance_mm,
    cylinder_cylinder_clearance_tangent_mm,
    point_cylinder_clearance_mm,
    segment_segment_distance_mm,
)
from planning.validity import MARGIN_COLUMNS, StateValidator
from tests.planning.test_margins_fast import SCENES, _states

B0 = np.array([0.0, 0.0, -120.0])
B1 = np.array([0.0, 0.0, 0.0])
RA, RB = 10.0, 11.0
LENGTH_MM = 60.0


def _witness(
    a0: np.ndarray,
    a1: np.ndarray,
    ra: float = RA,
    b0: np.ndarray = B0,
    b1: np.ndarray = B1,
    rb: float = RB,
    refine_below_mm: float = np.inf,
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """The tangent function's rows where the pair is apart and its bracket tight (the
    closest pair's direction and point), the others ``NaN``."""
    lo, up, d, w = cylinder_cylinder_clearance_tangent_mm(
        a0, a1, ra, b0, b1, rb, refine_below_mm=refine_below_mm
    )
    loose = ~((lo > 0.0) & (up - lo <= WITNESS_TIGHT_MM))
    d[loose] = np.nan
    w[loose] = np.nan
    return lo, up, d, w


def _pairs(n: int, seed: int) -> tuple[np.ndarray, np.ndarray]:
    """Random fragment-like cylinders around the bone's upper end (apart, near, overlapping)."""
    rng = np.random.default_rng(seed)
    a0 = rng.uniform([-35.0, -35.0, -40.0], [35.0, 35.0, 70.0], (n, 3))
    u = rng.normal(size=(n, 3))
    u /= np.linalg.norm(u, axis=1)[:, None]
    return a0, a0 + LENGTH_MM * u


@pytest.mark.parametrize("refine_below_mm", [np.inf, 4.0])
def test_witness_values_are_the_brackets(refine_below_mm: float) -> None:
    a0, a1 = _pairs(4000, seed=3)
    lo, up = cylinder_cylinder_clearance_mm(a0, a1, RA, B0, B1, RB, refine_below_mm=refine_below_mm)
    lo2, up2, d, w = _witness(a0, a1, refine_below_mm=refine_below_mm)
    np.testing.assert_array_equal(lo2, lo)
    np.testing.assert_array_equal(up2, up)
    held = ~np.isnan(d[:, 0])
    assert held.sum() > 300 and (~held).sum() > 500
    # only tight brackets of separated pairs, refined ones
    assert np.all(lo[held] > 0.0) and np.all(up[held] - lo[held] <= WITNESS_TIGHT_MM)
    assert np.all(np.isnan(w[~held]))
    overlap = lo <= 0.0
    assert overlap.any() and not held[overlap].any()
    if np.isfinite(refine_below_mm):  # pairs the cheap axes bound settles have none
        cheap = segment_segment_distance_mm(a0, a1, B0, B1) - RA - RB
        assert not held[cheap >= refine_below_mm].any()
    # the direction is a unit vector; the point lies on the first cylinder (the fragment)
    np.testing.assert_allclose(np.linalg.norm(d[held], axis=1), 1.0, atol=1e-12)
    on_a = point_cylinder_clearance_mm(w[held], a0[held], a1[held], RA)
    assert np.all(np.abs(on_a) <= 1e-9)
    # ... and it is the closest point: its distance from the bone is the bound, and the
    # bone's point nearest it lies along d from it (d is the best direction the bracket
    # sampled: the bound is tight to second order in its error, so d is close, not exact)
    to_b = point_cylinder_clearance_mm(w[held], B0, B1, RB)
    np.testing.assert_allclose(to_b, lo[held], atol=1e-6)
    y = w[held] + lo[held, None] * d[held]
    assert np.all(point_cylinder_clearance_mm(y, B0, B1, RB) <= 1e-3)


def _moved(
    a0: np.ndarray, a1: np.ndarray, twist: np.ndarray, t: float
) -> tuple[np.ndarray, np.ndarray]:
    """The cylinders moved rigidly by ``t`` times ``twist`` (rotation about ``a0``, then
    a translation)."""
    rot = Rotation.from_rotvec(t * twist[:3]).as_matrix()
    shift = t * twist[3:]
    return a0 + shift, a0 + shift + (a1 - a0) @ rot.T


@settings(max_examples=40, deadline=None)
@given(seed=st.integers(0, 2**31 - 1))
def test_tangent_slope_is_the_clearances(seed: int) -> None:
    # the tangent c - d . w(t) (the closest point moving with the body) has the slope of
    # the exact clearance wherever that is smooth (its central differences at two steps
    # agree): the envelope of the minimax distance
    rng = np.random.default_rng(seed)
    a0, a1 = _pairs(400, seed=seed % 1000)
    lo, _, d, w = _witness(a0, a1)
    held = np.flatnonzero(~np.isnan(d[:, 0]))
    twist = np.concatenate([rng.normal(size=3) * 0.01, rng.normal(size=3)])
    slopes = []
    for h in (1e-4, 1e-5):
        p0, p1 = _moved(a0[held], a1[held], twist, h)
        m0, m1 = _moved(a0[held], a1[held], twist, -h)
        slopes.append(
            (
                cylinder_cylinder_clearance_mm(p0, p1, RA, B0, B1, RB)[0]
                - cylinder_cylinder_clearance_mm(m0, m1, RA, B0, B1, RB)[0]
            )
            / (2.0 * h)
        )
    smooth = np.abs(slopes[0] - slopes[1]) < 1e-4
    assert smooth.mean() > 0.8
    c = lo[held] + np.sum(d[held] * w[held], axis=1)
    rel = w[held] - a0[held]
    h = 1e-4
    tangent = []
    for t in (h, -h):
        rot = Rotation.from_rotvec(t * twist[:3]).as_matrix()
        moved_w = a0[held] + t * twist[3:] + rel @ rot.T
        tangent.append(c - np.sum(d[held] * moved_w, axis=1))
    slope_tangent = (tangent[0] - tangent[1]) / (2.0 * h)
    # d is the best sampled direction, not the exact one (up to ~2e-4 rad off), and the
    # closest point moves at up to ~1.6 mm per unit of the twist: slopes agree to 1e-3
    np.testing.assert_allclose(slope_tangent[smooth], slopes[0][smooth], atol=1e-3)


def _near_pairs(n: int, seed: int) -> tuple[np.ndarray, np.ndarray]:
    """:func:`_pairs` and the same pairs apart, moved along their closest direction to
    within 0.001-0.3 mm of the bone (where a quarter of the brackets are looser than
    :data:`WITNESS_TIGHT_MM`)."""
    a0, a1 = _pairs(n, seed)
    lo, _, d, _ = _witness(a0, a1)
    ok = ~np.isnan(d[:, 0])
    gap = np.random.default_rng(seed).uniform(0.001, 0.3, int(ok.sum()))
    shift = (lo[ok] - gap)[:, None] * d[ok]
    return np.concatenate([a0, a0[ok] + shift]), np.concatenate([a1, a1[ok] + shift])


def _separation_along(d: np.ndarray, a0: np.ndarray, a1: np.ndarray) -> np.ndarray:
    """``min_B d.x - max_A d.x`` for the bone ``B`` and cylinders ``a0 -> a1`` of radius
    ``RA``, along unit directions ``d`` (the support functions of capped cylinders,
    written here independently of planning.collision)."""
    ub = (B1 - B0) / np.linalg.norm(B1 - B0)
    low_b = np.minimum(d @ B0, d @ B1) - RB * np.sqrt(np.maximum(1.0 - (d @ ub) ** 2, 0.0))
    return np.asarray(low_b - _support_a(d, a0, a1))


def _support_a(d: np.ndarray, a0: np.ndarray, a1: np.ndarray) -> np.ndarray:
    """``max_A d.x`` over cylinders ``a0 -> a1`` of radius ``RA``."""
    ua = (a1 - a0) / np.linalg.norm(a1 - a0, axis=1)[:, None]
    top = np.maximum(np.sum(d * a0, 1), np.sum(d * a1, 1))
    return np.asarray(top + RA * np.sqrt(np.maximum(1.0 - np.sum(d * ua, 1) ** 2, 0.0)))


@pytest.mark.parametrize("refine_below_mm", [np.inf, 4.0])
def test_the_tangent_function_has_one_on_every_row(refine_below_mm: float) -> None:
    """The bracket's values; where it is tight the closest pair (the witness tests above);
    elsewhere, for pairs apart, a unit direction and a point of the first cylinder
    (on the axis for the axes bound, on a rim for a loose bracket); none for overlaps."""
    a0, a1 = _near_pairs(3000, seed=3)
    lo, up = cylinder_cylinder_clearance_mm(a0, a1, RA, B0, B1, RB, refine_below_mm=refine_below_mm)
    lo2, up2, d, w = cylinder_cylinder_clearance_tangent_mm(
        a0, a1, RA, B0, B1, RB, refine_below_mm=refine_below_mm
    )
    np.testing.assert_array_equal(lo2, lo)
    np.testing.assert_array_equal(up2, up)
    tight = (lo > 0.0) & (up - lo <= WITNESS_TIGHT_MM)
    # none where the pair overlaps or touches; one on every other row
    held = ~np.isnan(d[:, 0])
    assert (lo <= 0.0).sum() > 50 and np.array_equal(held, lo > 0.0)
    assert np.array_equal(np.isnan(w[:, 0]), ~held)
    np.testing.assert_allclose(np.linalg.norm(d[held], axis=1), 1.0, atol=1e-12)
    assert np.all(point_cylinder_clearance_mm(w[held], a0[held], a1[held], RA) <= 1e-9)  # on A
    rest = ~tight & held
    assert rest.sum() > 500
    if np.isfinite(refine_below_mm):
        cheap = segment_segment_distance_mm(a0, a1, B0, B1) - RA - RB
        axes = cheap >= refine_below_mm
        assert axes.sum() > 100
        # the axes bound's direction joins the axes' closest points: w on A's axis
        on_axis = point_cylinder_clearance_mm(w[axes], a0[axes], a1[axes], 1e-9)
        assert np.all(on_axis <= 1e-6)
        rest &= ~axes
    # a loose bracket's lower is the separation along d, w A's support
    # point (d . w = max_A d . x); near d parallel to A's axis the rim term's square root
    # amplifies rounding to ~1e-7 mm
    sep = _separation_along(d[rest], a0[rest], a1[rest])
    np.testing.assert_allclose(sep, lo[rest], atol=1e-6)
    top_a = np.sum(d[rest] * w[rest], 1)
    np.testing.assert_allclose(top_a, _support_a(d[rest], a0[rest], a1[rest]), atol=1e-6)


@settings(max_examples=30, deadline=None)
@given(seed=st.integers(0, 2**31 - 1))
def test_the_tangent_slope_is_its_bounds(seed: int) -> None:
    """Off the tight rows the tangent has the slope of the bound it stands for: the axes'
    distance (less the radii) for the unrefined rows, the separation along the (fixed)
    direction ``d`` for a loose bracket of a pair apart."""
    rng = np.random.default_rng(seed)
    a0, a1 = _near_pairs(400, seed=seed % 1000)
    lo, _, d, w = cylinder_cylinder_clearance_tangent_mm(
        a0, a1, RA, B0, B1, RB, refine_below_mm=4.0
    )
    _, _, wd, _ = _witness(a0, a1, refine_below_mm=4.0)
    rows = np.flatnonzero(np.isnan(wd[:, 0]) & ~np.isnan(d[:, 0]))
    cheap = segment_segment_distance_mm(a0, a1, B0, B1) - RA - RB
    axes = cheap[rows] >= 4.0
    twist = np.concatenate([rng.normal(size=3) * 0.01, rng.normal(size=3)])
    c = lo[rows] + np.sum(d[rows] * w[rows], axis=1)
    rel = w[rows] - a0[rows]
    h = 1e-5
    bound, tangent = [], []
    for t in (h, -h):
        p0, p1 = _moved(a0[rows], a1[rows], twist, t)
        bound.append(
            np.where(
                axes,
                segment_segment_distance_mm(p0, p1, B0, B1) - RA - RB,
                _separation_along(d[rows], p0, p1),
            )
        )
        rot = Rotation.from_rotvec(t * twist[:3]).as_matrix()
        tangent.append(c - np.sum(d[rows] * (a0[rows] + t * twist[3:] + rel @ rot.T), axis=1))
    slope_bound = (bound[0] - bound[1]) / (2.0 * h)
    slope_tangent = (tangent[0] - tangent[1]) / (2.0 * h)
    # where the bound is smooth (a kink, e.g. an end face square to d, whose support point
    # is not unique, shows in the second difference at first order)
    at = np.where(axes, cheap[rows], _separation_along(d[rows], a0[rows], a1[rows]))
    smooth = np.abs(bound[0] + bound[1] - 2.0 * at) < 1e-8
    assert smooth.mean() > 0.5 and (smooth & ~axes).sum() > 20
    np.testing.assert_allclose(slope_tangent[smooth], slope_bound[smooth], atol=1e-3)


BONE_COLUMNS = (
    MARGIN_COLUMNS.index("bone_clearance_mm"),
    MARGIN_COLUMNS.index("fragment_far_bone_clearance_mm"),
)
"""The columns the fragment's bone clearance enters (6 and 12)."""


@pytest.mark.parametrize("name", ["sixdof_dock", "sixdof_dock offsets+docks", "sixdof_dock rings"])
def test_margins_for_gradient(name: str) -> None:
    scene, problem = SCENES[name]
    sv = StateValidator(scene)
    p, r = _states(problem, 200, seed=9)
    # near the docked goal, turned up to a few degrees (so rim contacts, not only the
    # end faces' face-to-face contact, where the clearance is not smooth)
    rng = np.random.default_rng(4)
    near = problem.goal.position_mm + rng.normal(scale=0.6, size=(200, 3))
    turn = Rotation.from_rotvec(rng.normal(size=(200, 3)) * np.deg2rad(2.0)).as_matrix()
    p = np.concatenate([p, near])
    r = np.concatenate([r, turn @ problem.goal.rotation])
    want = sv.margins(p, r)
    got, lin = sv.margins_for_gradient(p, r)
    np.testing.assert_array_equal(got, want)  # the same values
    assert lin is not None and lin.shape == (p.shape[0], 7)
    held = ~np.isnan(lin[:, 0])
    # every state apart has one (the closest pair's, or its bound's)
    frag_bone = want[:, BONE_COLUMNS[0]] - sv.contact_tolerance_mm
    assert held[frag_bone > 1e-9].all() and held.sum() > 200
    # the states whose bracket is tight: the closest pair's
    b = scene.bone
    assert b is not None and scene.fragment is not None
    ends = [np.array([*b.center_xy_mm, z]) for z in (b.z_min_mm, b.z_max_mm)]
    e1 = p - scene.fragment.length_mm * r[:, :, 2]
    _, _, wd, _ = _witness(p, e1, scene.fragment.radius_mm, ends[0], ends[1], b.radius_mm)
    tight = ~np.isnan(wd[:, 0])
    assert tight.sum() > 20
    # at its own states the tangent gives the same margins (to rounding)
    at, _ = sv.margins_for_gradient(p, r, lin)
    np.testing.assert_allclose(at, want, atol=1e-9, rtol=0)
    # probes either side, 1e-4 mm and 1e-5 rad away: only the bone columns differ, and
    # where the clearance is smooth (the two sides' changes cancel to second order; at
    # a face-to-face contact it is not) the tangent has its slope
    rng = np.random.default_rng(8)
    dp = rng.normal(size=p.shape) * 1e-4
    dw = rng.normal(size=p.shape) * 1e-5
    change, change_probe = [], []
    for sign in (1.0, -1.0):
        pp = p + sign * dp
        rr = Rotation.from_rotvec(sign * dw).as_matrix() @ r
        exact = sv.margins(pp, rr)
        probe, _ = sv.margins_for_gradient(pp, rr, lin)
        others = [k for k in range(len(MARGIN_COLUMNS)) if k not in BONE_COLUMNS]
        np.testing.assert_array_equal(probe[:, others], exact[:, others])
        np.testing.assert_array_equal(probe[~held], exact[~held])
        change.append(exact[:, BONE_COLUMNS[0]] - want[:, BONE_COLUMNS[0]])
        change_probe.append(probe[:, BONE_COLUMNS[0]] - want[:, BONE_COLUMNS[0]])
    smooth = tight & (np.abs(change[0] + change[1]) < 1e-8)
    assert smooth.sum() > 10
    slope = 0.5 * (change[0] - change[1])
    slope_probe = 0.5 * (change_probe[0] - change_probe[1])
    np.testing.assert_allclose(slope_probe[smooth], slope[smooth], rtol=1e-2, atol=1e-8)


def test_margins_for_gradient_without_a_bone() -> None:
    scene, problem = SCENES["paper"]
    sv = StateValidator(scene)
    p, r = _states(problem, 50, seed=1)
    got, lin = sv.margins_for_gradient(p, r)
    assert lin is None
    np.testing.assert_array_equal(got, sv.margins(p, r))
    assert sv.states_checked == 100
