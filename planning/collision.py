"""Exact distances and signed clearances between the primitives of a planning scene.

Everything is in mm in the base frame, vectorised over leading batch axes.
Sign convention, everywhere in this module: a *clearance* is the distance
between two bodies when they are apart (> 0) and minus the penetration depth
when they overlap (< 0); 0 is touching.

Primitives
----------
* keep-out sphere: centre ``c``, effective radius ``r`` (radius + safety margin);
* proximal bone (paper eq. 1): a solid cylinder parallel to base z, centre
  ``(x_f, y_f)``, radius ``r_safe``, occupying ``z_min < z < z_max``;
* distal fragment (solid model): a cylinder of radius ``r`` whose axis runs
  from ``e0`` to ``e1`` (see :class:`planning.scene.FragmentCylinder`);
* rods: capsules (segment joint centre to joint centre, radius = diameter / 2);
* rings: solid tori (centre circle of radius ``R``, tube radius ``a``).

Safety distances are uniform offsets of these solids (Minkowski sums with a
ball): the offset clearance is the clearance minus the offset, which the callers
(:mod:`planning.validity`) subtract.

Methods
-------
Point and segment against sphere and against the z-cylinder are closed form
(the segment-cylinder *intersection* test is exact; its *distance* is the
minimum of a convex function along the segment, found by golden-section search
to 1e-9 mm). Point against a finite cylinder is the exact signed distance.
Cylinder against cylinder is computed as a certified bracket: support-function
separations along candidate directions give a lower bound (for convex bodies
``A``, ``B``: ``sd(A, B) = max_|d|=1 -(h_A(d) + h_B(-d))``, so every direction
yields a lower bound of the signed distance, and a positive one is a
separating-axis certificate), and exact point-solid distances of witness points
give an upper bound. The candidates hold the closest pair's direction in every
configuration of separated cylinders (face normals, the axes' common normal, the
parallel closed form, and a search along each rim), so the *lower* bound, which
is reported, is the distance when the bodies are apart; when they overlap it is
minus the depth along the best direction found (at least the true depth).

Capsule against sphere is exact (segment-point distance). Capsule against
cylinder is the minimum of the cylinder's (convex, 1-Lipschitz) signed distance
along the segment, by golden-section search with a rigorous 1e-7 mm slack.
Point against torus is exact. Torus against cylinder is a conservative bound:
the ring's circle replaced by an inscribed 64-gon, each chord a capsule, minus
the sagitta (never above the truth, at most two sagittas below it).
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np
import numpy.typing as npt
from numpy.typing import ArrayLike

from planning.units import FloatArray

_EPS = 1e-12


def _dot(a: FloatArray, b: FloatArray) -> FloatArray:
    return np.asarray(np.einsum("...i,...i->...", a, b), dtype=float)


def _norm(a: FloatArray) -> FloatArray:
    return np.asarray(np.sqrt(_dot(a, a)), dtype=float)


# ---------------------------------------------------------------------------- spheres


def point_sphere_clearance_mm(
    points_mm: ArrayLike, centers_mm: ArrayLike, radii_mm: ArrayLike
) -> FloatArray:
    """Signed clearance of points from spheres.

    Parameters
    ----------
    points_mm : (N, 3) float
    centers_mm : (K, 3) float
    radii_mm : (K,) float

    Returns
    -------
    (N, K) float
        ``|p - c| - r``: negative inside (minus the depth below the surface).
    """
    p = np.asarray(points_mm, dtype=float).reshape(-1, 3)
    c = np.asarray(centers_mm, dtype=float).reshape(-1, 3)
    r = np.asarray(radii_mm, dtype=float).reshape(-1)
    return np.asarray(_norm(p[:, None, :] - c[None, :, :]) - r[None, :], dtype=float)


def segment_point_distance_mm(a_mm: ArrayLike, b_mm: ArrayLike, q_mm: ArrayLike) -> FloatArray:
    """Exact distance from segments ``a -> b`` to points ``q``, broadcasting over ``(..., 3)``."""
    a = np.asarray(a_mm, dtype=float)
    b = np.asarray(b_mm, dtype=float)
    q = np.asarray(q_mm, dtype=float)
    ab = b - a
    denom = _dot(ab, ab)
    t = np.where(denom > _EPS, _dot(q - a, ab) / np.where(denom > _EPS, denom, 1.0), 0.0)
    t = np.clip(t, 0.0, 1.0)
    return _norm(a + t[..., None] * ab - q)


def segment_sphere_clearance_mm(
    a_mm: ArrayLike, b_mm: ArrayLike, centers_mm: ArrayLike, radii_mm: ArrayLike
) -> FloatArray:
    """Exact signed clearance of straight segments from spheres.

    Parameters
    ----------
    a_mm, b_mm : (M, 3) float
        Segment end points.
    centers_mm : (K, 3) float
    radii_mm : (K,) float

    Returns
    -------
    (M, K) float
        Closest distance of the segment to the centre minus the radius.
    """
    a = np.asarray(a_mm, dtype=float).reshape(-1, 1, 3)
    b = np.asarray(b_mm, dtype=float).reshape(-1, 1, 3)
    c = np.asarray(centers_mm, dtype=float).reshape(1, -1, 3)
    r = np.asarray(radii_mm, dtype=float).reshape(1, -1)
    return np.asarray(segment_point_distance_mm(a, b, c) - r, dtype=float)


# ------------------------------------------------------------------------ z-cylinder


def point_zcylinder_clearance_mm(
    points_mm: ArrayLike,
    center_xy_mm: ArrayLike,
    radius_mm: float,
    z_min_mm: float,
    z_max_mm: float,
) -> FloatArray:
    """Exact signed distance of points from a solid cylinder parallel to base z.

    Returns
    -------
    (N,) float
        Distance to the cylinder outside, minus the distance to its surface inside.
    """
    p = np.asarray(points_mm, dtype=float).reshape(-1, 3)
    c = np.asarray(center_xy_mm, dtype=float).reshape(2)
    e0 = np.array([c[0], c[1], z_min_mm])
    e1 = np.array([c[0], c[1], z_max_mm])
    return point_cylinder_clearance_mm(p, e0, e1, radius_mm)


def point_in_zcylinder(
    points_mm: ArrayLike,
    center_xy_mm: ArrayLike,
    radius_mm: float,
    z_min_mm: float,
    z_max_mm: float,
) -> np.ndarray:
    """Paper eq. 1, negated: ``(x-x_f)^2 + (y-y_f)^2 < r^2`` and ``z_min < z < z_max``. ``(N,)``."""
    p = np.asarray(points_mm, dtype=float).reshape(-1, 3)
    c = np.asarray(center_xy_mm, dtype=float).reshape(2)
    rho2 = (p[:, 0] - c[0]) ** 2 + (p[:, 1] - c[1]) ** 2
    return np.asarray((rho2 < radius_mm**2) & (p[:, 2] > z_min_mm) & (p[:, 2] < z_max_mm))


def segment_hits_zcylinder(
    a_mm: ArrayLike,
    b_mm: ArrayLike,
    center_xy_mm: ArrayLike,
    radius_mm: float,
    z_min_mm: float,
    z_max_mm: float,
) -> np.ndarray:
    """Exact test whether segments enter the open cylinder of paper eq. 1.

    The segment is clipped to the open slab ``z_min < z < z_max``; it enters the
    cylinder iff the clipped piece passes closer than ``radius_mm`` to the axis
    (a closed-form 2-D point-segment distance).

    Returns
    -------
    (M,) bool
    """
    a = np.asarray(a_mm, dtype=float).reshape(-1, 3)
    b = np.asarray(b_mm, dtype=float).reshape(-1, 3)
    c = np.asarray(center_xy_mm, dtype=float).reshape(2)
    dz = b[:, 2] - a[:, 2]
    flat = np.abs(dz) < _EPS
    safe = np.where(flat, 1.0, dz)
    t_lo = np.where(flat, 0.0, np.minimum((z_min_mm - a[:, 2]) / safe, (z_max_mm - a[:, 2]) / safe))
    t_hi = np.where(flat, 1.0, np.maximum((z_min_mm - a[:, 2]) / safe, (z_max_mm - a[:, 2]) / safe))
    in_slab_flat = (a[:, 2] > z_min_mm) & (a[:, 2] < z_max_mm)
    t0 = np.maximum(t_lo, 0.0)
    t1 = np.minimum(t_hi, 1.0)
    overlaps = np.where(flat, in_slab_flat, t0 < t1)
    a2 = a[:, :2] + t0[:, None] * (b[:, :2] - a[:, :2])
    b2 = a[:, :2] + t1[:, None] * (b[:, :2] - a[:, :2])
    d = segment_point_distance_mm(
        np.concatenate([a2, np.zeros((a.shape[0], 1))], axis=1),
        np.concatenate([b2, np.zeros((a.shape[0], 1))], axis=1),
        np.array([c[0], c[1], 0.0]),
    )
    return np.asarray(overlaps & (d < radius_mm))


_GOLDEN = (np.sqrt(5.0) - 1.0) / 2.0


def segment_zcylinder_clearance_mm(
    a_mm: ArrayLike,
    b_mm: ArrayLike,
    center_xy_mm: ArrayLike,
    radius_mm: float,
    z_min_mm: float,
    z_max_mm: float,
    iterations: int = 80,
) -> FloatArray:
    """Signed clearance of segments from the z-cylinder: ``min_t sd(a + t (b - a))``.

    The signed distance of a convex body is convex, so its minimum along a
    segment is found by golden-section search (80 iterations shrink the bracket
    by ``0.618**80 ~ 2e-17``: exact to rounding). Use :func:`segment_hits_zcylinder`
    for the yes/no question; it is closed form and cheaper.

    Returns
    -------
    (M,) float
    """
    a = np.asarray(a_mm, dtype=float).reshape(-1, 3)
    b = np.asarray(b_mm, dtype=float).reshape(-1, 3)

    def f(t: FloatArray) -> FloatArray:
        pts = a + t[:, None] * (b - a)
        return point_zcylinder_clearance_mm(pts, center_xy_mm, radius_mm, z_min_mm, z_max_mm)

    lo = np.zeros(a.shape[0])
    hi = np.ones(a.shape[0])
    x1 = hi - _GOLDEN * (hi - lo)
    x2 = lo + _GOLDEN * (hi - lo)
    f1, f2 = f(x1), f(x2)
    for _ in range(iterations):
        left = f1 <= f2
        hi = np.where(left, x2, hi)
        lo = np.where(left, lo, x1)
        x1n = hi - _GOLDEN * (hi - lo)
        x2n = lo + _GOLDEN * (hi - lo)
        x1, x2 = x1n, x2n
        f1, f2 = f(x1), f(x2)
    ends = np.minimum(f(np.zeros(a.shape[0])), f(np.ones(a.shape[0])))
    return np.asarray(np.minimum(np.minimum(f1, f2), ends), dtype=float)


# ------------------------------------------------------------- arbitrary cylinders


def cylinder_support_mm(
    e0_mm: FloatArray, e1_mm: FloatArray, radius_mm: ArrayLike, d: FloatArray
) -> FloatArray:
    """Support function ``h(d) = max_{x in cylinder} d . x`` of solid cylinders.

    Parameters
    ----------
    e0_mm, e1_mm : (..., 3) float
        Centres of the two end discs.
    radius_mm : float or (...,) float
    d : (..., 3) float
        Directions (need not be unit; ``h`` is positively homogeneous).
    """
    axis = e1_mm - e0_mm
    length = _norm(axis)
    u = axis / np.maximum(length, _EPS)[..., None]
    du = _dot(d, u)
    perp = np.sqrt(np.maximum(_dot(d, d) - du**2, 0.0))
    return np.asarray(
        np.maximum(_dot(d, e0_mm), _dot(d, e1_mm)) + np.asarray(radius_mm) * perp, dtype=float
    )


def project_onto_cylinder_mm(
    points_mm: FloatArray, e0_mm: FloatArray, e1_mm: FloatArray, radius_mm: ArrayLike
) -> FloatArray:
    """Closest points of solid cylinders to ``points_mm`` (the points themselves inside)."""
    axis = e1_mm - e0_mm
    length = _norm(axis)
    u = axis / np.maximum(length, _EPS)[..., None]
    rel = points_mm - e0_mm
    s = _dot(rel, u)
    radial = rel - s[..., None] * u
    rho = _norm(radial)
    scale = np.minimum(1.0, np.asarray(radius_mm) / np.maximum(rho, _EPS))
    s_clipped = np.clip(s, 0.0, length)
    return np.asarray(e0_mm + s_clipped[..., None] * u + scale[..., None] * radial, dtype=float)


def point_cylinder_clearance_mm(
    points_mm: ArrayLike, e0_mm: ArrayLike, e1_mm: ArrayLike, radius_mm: ArrayLike
) -> FloatArray:
    """Exact signed distance of points from solid cylinders (broadcast over ``(..., 3)``)."""
    p = np.asarray(points_mm, dtype=float)
    e0 = np.asarray(e0_mm, dtype=float)
    e1 = np.asarray(e1_mm, dtype=float)
    axis = e1 - e0
    length = _norm(axis)
    u = axis / np.maximum(length, _EPS)[..., None]
    rel = p - e0
    s = _dot(rel, u)
    rho = _norm(rel - s[..., None] * u)
    dr = rho - np.asarray(radius_mm)
    ds = np.maximum(-s, s - length)
    outside = np.hypot(np.maximum(dr, 0.0), np.maximum(ds, 0.0))
    inside = np.minimum(np.maximum(dr, ds), 0.0)
    return np.asarray(outside + inside, dtype=float)


def cylinder_sphere_clearance_mm(
    e0_mm: ArrayLike,
    e1_mm: ArrayLike,
    cylinder_radius_mm: float,
    centers_mm: ArrayLike,
    radii_mm: ArrayLike,
) -> FloatArray:
    """Exact signed clearance between cylinders and spheres.

    For a convex body and a ball, ``sd(body, ball) = sd_body(centre) - r``
    holds inside as well as outside, so this is exact including the depth.

    Parameters
    ----------
    e0_mm, e1_mm : (N, 3) float
        End-disc centres of ``N`` cylinders (e.g. the fragment at ``N`` poses).
    centers_mm : (K, 3) float
    radii_mm : (K,) float

    Returns
    -------
    (N, K) float
    """
    e0 = np.asarray(e0_mm, dtype=float).reshape(-1, 1, 3)
    e1 = np.asarray(e1_mm, dtype=float).reshape(-1, 1, 3)
    c = np.asarray(centers_mm, dtype=float).reshape(1, -1, 3)
    r = np.asarray(radii_mm, dtype=float).reshape(1, -1)
    return np.asarray(point_cylinder_clearance_mm(c, e0, e1, cylinder_radius_mm) - r, dtype=float)


def fibonacci_directions(n: int) -> FloatArray:
    """``(n, 3)`` unit vectors spread evenly over the sphere (the Fibonacci lattice)."""
    k = np.arange(n) + 0.5
    phi = np.arccos(1.0 - 2.0 * k / n)
    theta = np.pi * (1.0 + 5.0**0.5) * k
    return np.stack([np.cos(theta) * np.sin(phi), np.sin(theta) * np.sin(phi), np.cos(phi)], axis=1)


_DIRECTIONS = fibonacci_directions(96)


def cylinder_cylinder_clearance_mm(
    a0_mm: ArrayLike,
    a1_mm: ArrayLike,
    radius_a_mm: float,
    b0_mm: ArrayLike,
    b1_mm: ArrayLike,
    radius_b_mm: float,
    iterations: int = 40,
    refine_below_mm: float = np.inf,
) -> tuple[FloatArray, FloatArray]:
    """Certified bracket ``(lower, upper)`` of the signed clearance of cylinder pairs.

    Parameters
    ----------
    a0_mm, a1_mm : (N, 3) float
        End-disc centres of the first cylinders.
    b0_mm, b1_mm : (N, 3) or (3,) float
        End-disc centres of the second cylinders.
    radius_a_mm, radius_b_mm : float
    iterations : int
        Unused (the bracket is no longer iterative); kept so callers need not change.
    refine_below_mm : float
        Pairs whose cheap bound -- the distance of the two axes (segments) minus both
        radii, a lower bound because each cylinder lies inside the capsule around
        its axis -- is ``>= refine_below_mm`` keep that bound as ``lower`` (it is
        then at least ``refine_below_mm``) and the distance of the axes' closest
        points (both inside the cylinders) as ``upper``; only the others are bracketed
        exactly (see :func:`_cylinder_cylinder_bracket_mm`). The default refines every
        pair.

    Returns
    -------
    lower : (N,) float
        A proven lower bound of the signed clearance, ``max_d -(h_A(d) + h_B(-d))``
        over candidate directions that hold the closest pair's direction in every
        configuration: when the solids are apart it is the distance (measured within
        1e-6 mm of an independent SLSQP distance; the bound itself is proven, its
        tightness rests on the rim search's first samples, 15 deg apart, falling in the
        closest point's basin). ``lower > 0`` certifies separation. When
        they overlap it is minus the depth along the best direction found (at least
        the true depth; the candidates and 96 fixed directions).
    upper : (N,) float
        The least distance from a witness point of one solid to the other (``0``
        when one lies inside): an upper bound of the distance.
    """
    lower, upper, _ = _cylinder_cylinder_clearance(
        a0_mm, a1_mm, radius_a_mm, b0_mm, b1_mm, radius_b_mm, refine_below_mm, track=False
    )
    return lower, upper


WITNESS_TIGHT_MM = 1e-6
"""A pair's closest direction and point (its witness) are returned where its bracket is this
tight (and positive); elsewhere the tangent of the bound
(:func:`cylinder_cylinder_clearance_tangent_mm`)."""


def cylinder_cylinder_clearance_tangent_mm(
    a0_mm: ArrayLike,
    a1_mm: ArrayLike,
    radius_a_mm: float,
    b0_mm: ArrayLike,
    b1_mm: ArrayLike,
    radius_b_mm: float,
    refine_below_mm: float = np.inf,
) -> tuple[FloatArray, FloatArray, FloatArray, FloatArray]:
    """:func:`cylinder_cylinder_clearance_mm` with, per pair, a direction and a point whose
    tangent is the clearance's (or its bound's).

    Returns ``(lower, upper, d, w)``, the bracket's values to the last bit. For the second
    cylinder held fixed, ``lower``'s derivative in the first's placement is
    ``-d . (velocity of w)`` (``w`` moving with the first cylinder): what an optimiser's
    finite differences need without a bracket per probe
    (:meth:`planning.validity.StateValidator.margins_for_gradient`).

    * Apart and tight (``lower > 0``, ``upper - lower <=`` :data:`WITNESS_TIGHT_MM`):
      ``d`` the unit direction from the first cylinder to the second whose separation is
      ``lower``, ``w`` the first cylinder's closest point (the envelope of the minimax
      distance);
    * the unrefined axes bound (``|c_b - c_a| - r_a - r_b``, ``c_a``, ``c_b`` the axes'
      closest points): ``d`` the unit vector from ``c_a`` to ``c_b``, ``w = c_a`` (the
      closest-point parameters are stationary: the envelope of the axes' distance);
    * a loose bracket of a pair apart (``lower`` the separation ``min_B d.x - max_A d.x``
      along its direction ``d``): ``w`` the first cylinder's support point along ``d``
      (the rim point farthest along it), the derivative with ``d`` held fixed.

    ``NaN`` rows where the pair overlaps or touches (``lower <= 0``: the best of many
    directions, some fixed, some moving with the pair, whose fixed-``d`` slope misled
    SLSQP: sixdof_dock seed 59's first solve ran out of its 300 iterations, 5.4 s) and
    where the axes meet. The values an optimiser is judged by stay the bracket's.
    """
    lower, upper, tracked = _cylinder_cylinder_clearance(
        a0_mm, a1_mm, radius_a_mm, b0_mm, b1_mm, radius_b_mm, refine_below_mm, track=True
    )
    assert tracked is not None
    d, w = tracked
    a0, a1, b0, b1 = _cylinder_pairs(a0_mm, a1_mm, b0_mm, b1_mm)
    tight = (lower > 0.0) & (upper - lower <= WITNESS_TIGHT_MM)
    axes = np.flatnonzero(np.isnan(d[:, 0]))
    if axes.size:
        va = a1[axes] - a0[axes]
        s, t = _segment_closest_parameters(a0[axes], va, b0[axes], b1[axes] - b0[axes])
        ca = a0[axes] + s[:, None] * va
        g = b0[axes] + t[:, None] * (b1[axes] - b0[axes]) - ca
        gn = np.sqrt(_dot(g, g))
        ok = gn > 1e-12
        d[axes] = np.where(ok[:, None], g / np.where(ok, gn, 1.0)[:, None], np.nan)
        w[axes] = np.where(ok[:, None], ca, np.nan)
    loose = ~tight & (lower > 0.0)
    loose[axes] = False
    over = ~tight & ~(lower > 0.0)
    over[axes] = False
    d[over] = np.nan
    w[over] = np.nan
    rows = np.flatnonzero(loose)
    if rows.size:
        va = a1[rows] - a0[rows]
        ua = va / np.maximum(np.sqrt(_dot(va, va)), _EPS)[:, None]
        w[rows] = _support_points(d[rows][:, None], a0[rows], a1[rows], ua, radius_a_mm)[:, 0]
    return lower, upper, d, w


def _cylinder_pairs(
    a0_mm: ArrayLike, a1_mm: ArrayLike, b0_mm: ArrayLike, b1_mm: ArrayLike
) -> tuple[FloatArray, FloatArray, FloatArray, FloatArray]:
    """The ends of ``N`` cylinder pairs as ``(N, 3)`` arrays (the second's broadcast)."""
    a0 = np.asarray(a0_mm, dtype=float).reshape(-1, 3)
    a1 = np.asarray(a1_mm, dtype=float).reshape(-1, 3)
    n = a0.shape[0]
    b0 = np.broadcast_to(np.asarray(b0_mm, dtype=float).reshape(-1, 3), (n, 3))
    b1 = np.broadcast_to(np.asarray(b1_mm, dtype=float).reshape(-1, 3), (n, 3))
    return a0, a1, b0, b1


def _cylinder_cylinder_clearance(
    a0_mm: ArrayLike,
    a1_mm: ArrayLike,
    radius_a_mm: float,
    b0_mm: ArrayLike,
    b1_mm: ArrayLike,
    radius_b_mm: float,
    refine_below_mm: float,
    track: bool,
) -> tuple[FloatArray, FloatArray, tuple[FloatArray, FloatArray] | None]:
    """The bracket of :func:`cylinder_cylinder_clearance_mm`, with the directions and
    points of :func:`_cylinder_cylinder_bracket_mm` when ``track`` (``NaN`` rows: the
    axes bound)."""
    a0, a1, b0, b1 = _cylinder_pairs(a0_mm, a1_mm, b0_mm, b1_mm)
    n = a0.shape[0]
    if not np.isfinite(refine_below_mm):
        return _cylinder_cylinder_bracket_mm(a0, a1, radius_a_mm, b0, b1, radius_b_mm, track)
    axes_mm = segment_segment_distance_mm(a0, a1, b0, b1)
    lower = np.asarray(axes_mm - radius_a_mm - radius_b_mm, dtype=float)
    upper = np.asarray(axes_mm, dtype=float).copy()
    tracked = (np.full((n, 3), np.nan), np.full((n, 3), np.nan)) if track else None
    near = np.flatnonzero(~(lower >= refine_below_mm))
    if near.size:
        lower[near], upper[near], t_near = _cylinder_cylinder_bracket_mm(
            a0[near], a1[near], radius_a_mm, b0[near], b1[near], radius_b_mm, track
        )
        if tracked is not None and t_near is not None:
            tracked[0][near] = t_near[0]
            tracked[1][near] = t_near[1]
    return lower, upper, tracked


def cylinder_zcylinder_separation_lower_mm(
    a0_mm: FloatArray,
    a1_mm: FloatArray,
    radius_a_mm: float,
    center_xy_mm: ArrayLike,
    z_min_mm: float,
    z_max_mm: float,
    radius_b_mm: float,
) -> FloatArray:
    """A cheap proven lower bound of the signed clearance of cylinders from a z-cylinder.

    The best support-function separation ``min_B d.x - max_A d.x`` over three
    directions: ``+z`` and ``-z`` (``A`` below or above ``B``'s end faces) and the
    horizontal direction from the point of ``A``'s axis nearest ``B``'s axis line to
    that line (``A`` beside ``B``). Every unit direction gives a lower bound of the
    signed clearance (module docstring), so the result is one, however loose. Unlike
    :func:`cylinder_cylinder_clearance_mm` it is not the distance; it costs a few
    array operations, which is what the motion check's far-part bone column
    (:meth:`planning.validity.StateValidator.margins`) wants.

    Parameters
    ----------
    a0_mm, a1_mm : (N, 3) float
        End-disc centres of the cylinders (distinct).
    radius_a_mm : float
    center_xy_mm : (2,) float
        Axis of the z-cylinder ``B``.
    z_min_mm, z_max_mm, radius_b_mm : float
        Its end faces and radius.

    Returns
    -------
    (N,) float, mm
    """
    a0 = np.asarray(a0_mm, dtype=float)
    a1 = np.asarray(a1_mm, dtype=float)
    d = a1 - a0
    length = np.sqrt(_dot(d, d))
    uz = d[:, 2] / length
    # A's half-width across z (its rims' spread): r sin(angle of the axis to z)
    spread_z = radius_a_mm * np.sqrt(np.maximum(1.0 - uz * uz, 0.0))
    below = z_min_mm - (np.maximum(a0[:, 2], a1[:, 2]) + spread_z)
    above = (np.minimum(a0[:, 2], a1[:, 2]) - spread_z) - z_max_mm
    # horizontal: the axis point nearest B's axis (in xy), and the direction to it
    c = np.asarray(center_xy_mm, dtype=float)
    wx = a0[:, 0] - c[0]
    wy = a0[:, 1] - c[1]
    dx, dy = d[:, 0], d[:, 1]
    dd = dx * dx + dy * dy
    flat = dd > 1e-12
    t = np.where(flat, np.clip(-(wx * dx + wy * dy) / np.where(flat, dd, 1.0), 0.0, 1.0), 0.5)
    hx = wx + t * dx  # from B's axis to that point
    hy = wy + t * dy
    hn = np.sqrt(hx * hx + hy * hy)
    ok = hn > 1e-12
    hx = hx / np.where(ok, hn, 1.0)
    hy = hy / np.where(ok, hn, 1.0)
    # along h: B's support is radius_b (from its axis); A's least extent is its nearer
    # end's minus its rim spread across h
    ex0 = wx * hx + wy * hy
    ex1 = ex0 + dx * hx + dy * hy
    uh = (dx * hx + dy * hy) / length
    spread_h = radius_a_mm * np.sqrt(np.maximum(1.0 - uh * uh, 0.0))
    beside = np.where(ok, np.minimum(ex0, ex1) - spread_h - radius_b_mm, -np.inf)
    return np.asarray(np.maximum(np.maximum(below, above), beside), dtype=float)


_RIM_SAMPLES = 24
"""Samples of the first (uniform) pass of the rim search, per rim."""
_RIM_ZOOM = 9
"""Samples per zoom pass of the rim search (each pass shrinks the window 4x)."""
_RIM_PASSES = 2
"""Zoom passes: samples ``(2 pi / 24) / 4**2`` = 0.016 rad apart, then one parabolic step."""
_RIM_COS = np.cos(np.arange(_RIM_SAMPLES) * 2.0 * np.pi / _RIM_SAMPLES)
_RIM_SIN = np.sin(np.arange(_RIM_SAMPLES) * 2.0 * np.pi / _RIM_SAMPLES)
_RIM_ZOOMS = tuple(
    (np.cos(h * np.linspace(-1.0, 1.0, _RIM_ZOOM)), np.sin(h * np.linspace(-1.0, 1.0, _RIM_ZOOM)))
    for h in 2.0 * np.pi / _RIM_SAMPLES * (2.0 / (_RIM_ZOOM - 1)) ** np.arange(_RIM_PASSES)
)
"""Per zoom pass, ``cos`` and ``sin`` of the offsets from the best angle so far."""
_RIM_STEP_LAST = 2.0 * np.pi / _RIM_SAMPLES * (2.0 / (_RIM_ZOOM - 1)) ** _RIM_PASSES
"""Angle between neighbouring samples of the last zoom pass (rad)."""
_RIM_TABLE = np.array([[0, 2, 3, 5], [1, 2, 3, 5], [3, 5, 0, 2], [4, 5, 0, 2]])
"""Per rim (``a0``, ``a1``, ``b0``, ``b1``): rows of the frame holding its centre, its
normal, the other cylinder's first end and the other's axis."""
_X_AXIS = np.array([1.0, 0.0, 0.0])
_Y_AXIS = np.array([0.0, 1.0, 0.0])
_DONE_MM = 1e-9
"""A pair whose witness (upper) and separation (lower) bounds agree this closely is exact."""


def _separations_along(
    d: FloatArray, frame: FloatArray, radius_a_mm: float, radius_b_mm: float, unit: bool = False
) -> FloatArray:
    """``(M, C)`` separations ``min_B d.x - max_A d.x`` along directions ``d``.

    ``d`` is ``(M, C, 3)`` or, shared by every pair, ``(C, 3)``; ``unit`` says it is
    already normalised. ``frame`` is ``(M, 6, 3)``: ``a0, a1, u_a, b0, b1, u_b`` (unit
    axes). Each value is a lower bound of the signed clearance (a positive one is a
    separating axis); directions of norm below 1e-12 give ``-inf``.
    """
    p = np.matmul(d, frame.transpose(0, 2, 1))  # (M, C, 6): every direction . every vector
    ok: npt.NDArray[np.bool_] | bool = True
    if not unit:
        norm = np.sqrt(_dot(d, d))
        ok = norm > 1e-12
        p /= np.where(ok, norm, 1.0)[..., None]
    h_a = np.maximum(p[..., 0], p[..., 1]) + radius_a_mm * np.sqrt(
        np.maximum(1.0 - p[..., 2] ** 2, 0.0)
    )
    l_b = np.minimum(p[..., 3], p[..., 4]) - radius_b_mm * np.sqrt(
        np.maximum(1.0 - p[..., 5] ** 2, 0.0)
    )
    return np.asarray(np.where(ok, l_b - h_a, -np.inf), dtype=float)


def _cylinder_sdf_mm(
    x: FloatArray, e0: FloatArray, u: FloatArray, length: FloatArray, radius: ArrayLike
) -> FloatArray:
    """Exact signed distance of points ``x`` (M, K, 3) from cylinders ``(M, 3)``/``(M,)``."""
    rel = x - e0[:, None, :]
    s = np.matmul(rel, u[:, :, None])[..., 0]
    rho = np.sqrt(np.maximum(_dot(rel, rel) - s * s, 0.0))
    dr = rho - radius
    ds = np.maximum(-s, s - length[:, None])
    return np.asarray(
        np.hypot(np.maximum(dr, 0.0), np.maximum(ds, 0.0)) + np.minimum(np.maximum(dr, ds), 0.0),
        dtype=float,
    )


def _support_points(
    d: FloatArray, e0: FloatArray, e1: FloatArray, u: FloatArray, radius_mm: float
) -> FloatArray:
    """Points of cylinders ``(M, 3)`` on a rim, extreme along ``d`` (M, K, 3).

    Used as witnesses only: when ``d`` is nearly parallel to the axis the component
    across it is lost to cancellation, so it is orthogonalised twice, which keeps the
    point on the rim (inside the solid) whatever its direction.
    """
    du = np.matmul(d, u[:, :, None])  # (M, K, 1)
    end = np.where(du > 0.0, e1[:, None, :], e0[:, None, :])  # u points from e0 to e1
    perp = d - du * u[:, None, :]
    perp -= np.matmul(perp, u[:, :, None]) * u[:, None, :]
    pn = np.sqrt(_dot(perp, perp))
    scale = np.where(pn > 1e-12, radius_mm / np.maximum(pn, 1e-300), 0.0)
    return np.asarray(end + scale[..., None] * perp, dtype=float)


def _segment_closest_parameters(
    p0: FloatArray, d1: FloatArray, q0: FloatArray, d2: FloatArray
) -> tuple[FloatArray, FloatArray]:
    """Parameters ``s, t`` in [0, 1] of the closest points of ``p0 + s d1``, ``q0 + t d2``.

    Ericson 5.1.9 (as :func:`segment_segment_distance_mm`; the segments have length).
    """
    r = p0 - q0
    a = _dot(d1, d1)
    e = _dot(d2, d2)
    f = _dot(d2, r)
    c = _dot(d1, r)
    b = _dot(d1, d2)
    denom = a * e - b * b
    general = denom > 1e-12 * a * e
    s = np.minimum(
        np.maximum(np.where(general, (b * f - c * e) / np.where(general, denom, 1.0), 0.0), 0.0),
        1.0,
    )
    t = (b * s + f) / e
    s = np.minimum(
        np.maximum(np.where(t < 0.0, -c / a, np.where(t > 1.0, (b - c) / a, s)), 0.0), 1.0
    )
    return s, np.minimum(np.maximum(t, 0.0), 1.0)


_ROLL1 = np.array([1, 2, 0])
_ROLL2 = np.array([2, 0, 1])


def _cross3(a: FloatArray, b: FloatArray) -> FloatArray:
    """``a x b`` over the last axis (cheaper than ``np.cross`` on small arrays)."""
    return np.asarray(
        a[..., _ROLL1] * b[..., _ROLL2] - a[..., _ROLL2] * b[..., _ROLL1], dtype=float
    )


def _cylinder_cylinder_bracket_mm(
    a0: FloatArray,
    a1: FloatArray,
    radius_a_mm: float,
    b0: FloatArray,
    b1: FloatArray,
    radius_b_mm: float,
    track: bool = False,
) -> tuple[FloatArray, FloatArray, tuple[FloatArray, FloatArray] | None]:
    """The exact bracket of :func:`cylinder_cylinder_clearance_mm` (``(N, 3)`` ends), and
    when ``track`` ``(d, w)`` (else ``None``): the unit direction whose separation is
    ``lower`` and the point of the first cylinder nearest the witness that gives
    ``upper`` (the witness itself when it lies on the first cylinder).

    ``lower`` is the best separation ``min_B d.x - max_A d.x`` (a proven lower bound
    for every unit ``d``) over candidate directions that hold the true one in every
    configuration of two separated cylinders. Let ``x in A``, ``y in B`` be a closest
    pair and ``d* = (y - x) / |y - x|`` (``sep(d*)`` is the distance):

    * ``y`` in the open end face of ``B``: ``d* = +-u_b``; ``x`` in that of ``A``:
      ``d* = +-u_a``;
    * both on the open lateral surfaces: ``d*`` is normal to both axes (their cross
      product; for parallel axes the perpendicular from ``A``'s axis to ``B``'s, and
      the closed form of parallel cylinders, whose difference body is a cylinder);
    * ``x`` on a rim of ``A`` (or ``y`` on a rim of ``B``): the rim search below finds
      the rim point nearest the other solid (the exact point-cylinder distance along
      the circle: 24 samples, 2 zoom passes of 9, a parabolic step) and takes as
      candidates the direction to its projection and, when the projection lies on the
      other's rim, the common normal of the two rims' tangents (well conditioned even
      at contact).

    ``upper`` is the least exact point-solid distance over witness points of one solid
    (support points along the face normals, the points nearest the other's axis, the
    rim search's points), clipped at 0: never below the distance. Pairs whose bounds
    agree within :data:`_DONE_MM` after the closed-form candidates skip the rim search.
    When ``lower < 0`` (the solids overlap, or touch) the 96 fixed directions
    :data:`_DIRECTIONS` are added: ``lower`` is then minus the depth along the best
    direction found (at least the true depth), as before.

    ``B``'s face normals and ``A``'s support points along them come first: pairs apart
    whose closest points lie on an end face of ``B`` (a fragment below or above the
    bone) are decided there, within :data:`_DONE_MM`, at a fraction of the cost; the
    others go on with the rest of the candidates and witnesses.
    """
    va = a1 - a0
    vb = b1 - b0
    la = np.sqrt(_dot(va, va))
    lb = np.sqrt(_dot(vb, vb))
    ua = va / np.maximum(la, _EPS)[:, None]
    ub = vb / np.maximum(lb, _EPS)[:, None]
    frame = np.stack([a0, a1, ua, b0, b1, ub], axis=1)
    # 1. B's face normals, and A's support points along them as witnesses
    faces_b = np.stack([ub, -ub], axis=1)
    sep_b = _separations_along(faces_b, frame, radius_a_mm, radius_b_mm, unit=True)
    lower = np.max(sep_b, axis=1)
    best: FloatArray | None = None
    if track:
        best = np.asarray(faces_b[np.arange(la.size), np.argmax(sep_b, axis=1)], dtype=float)
    sup_a = _support_points(faces_b, a0, a1, ua, radius_a_mm)
    sdf_sup_a = _cylinder_sdf_mm(sup_a, b0, ub, lb, radius_b_mm)
    upper = np.min(sdf_sup_a, axis=1)
    wit: FloatArray | None = None
    if track:
        wit = np.asarray(sup_a[np.arange(la.size), np.argmin(sdf_sup_a, axis=1)], dtype=float)
    done = (lower > 0.0) & (upper - lower <= _DONE_MM)
    if done.all():
        return lower, np.maximum(upper, 0.0), _tracked(best, wit)
    # 2. the others: every other candidate and witness
    rest = np.flatnonzero(~done)
    if rest.size < done.size:
        a0, a1, b0, b1, va, vb = a0[rest], a1[rest], b0[rest], b1[rest], va[rest], vb[rest]
        la, lb, ua, ub, frame = la[rest], lb[rest], ua[rest], ub[rest], frame[rest]
    lo, up = lower[rest], upper[rest]
    d_lo = best[rest] if best is not None else None
    w_up = wit[rest] if wit is not None else None
    s, t = _segment_closest_parameters(a0, va, b0, vb)
    ca = a0 + s[:, None] * va
    cb = b0 + t[:, None] * vb
    g = cb - ca
    gp = g - _dot(g, ua)[:, None] * ua
    # parallel model: B's extent along u_a and its offset gp across it (exact when parallel)
    cos_ab = _dot(ua, ub)
    spread = radius_b_mm * np.sqrt(np.maximum(1.0 - cos_ab**2, 0.0))
    b_lo = np.minimum(_dot(ua, b0), _dot(ua, b1)) - spread
    b_hi = np.maximum(_dot(ua, b0), _dot(ua, b1)) + spread
    z = np.minimum(np.maximum(0.0, b_lo - _dot(ua, a1)), b_hi - _dot(ua, a0))
    gn = np.sqrt(_dot(gp, gp))
    shrink = np.maximum(0.0, 1.0 - (radius_a_mm + radius_b_mm) / np.maximum(gn, 1e-300))
    k_par = shrink[:, None] * gp + z[:, None] * ua
    cr = _cross3(ua, ub)
    cands = np.stack([ua, -ua, cr, -cr, gp, g, k_par], axis=1)
    sep_c = _separations_along(cands, frame, radius_a_mm, radius_b_mm)
    if d_lo is not None:
        _keep_best(lo, d_lo, sep_c, cands)
    lo = np.maximum(lo, np.max(sep_c, axis=1))
    # witnesses: the rim points on the axes' closest-point line (side by side, these
    # realise the common normal), the end centres
    gq = g - _dot(g, ub)[:, None] * ub
    side_a = (radius_a_mm / np.maximum(gn, 1e-300))[:, None] * gp
    side_b = (radius_b_mm / np.maximum(np.sqrt(_dot(gq, gq)), 1e-300))[:, None] * gq
    on_a = np.stack([ca + side_a, a0, a1], axis=1)
    sdf_a = _cylinder_sdf_mm(on_a, b0, ub, lb, radius_b_mm)
    on_b = np.concatenate(
        [
            _support_points(np.stack([ua, -ua], axis=1), b0, b1, ub, radius_b_mm),
            np.stack([cb - side_b, b0, b1], axis=1),
        ],
        axis=1,
    )
    sdf_b = _cylinder_sdf_mm(on_b, a0, ua, la, radius_a_mm)
    if w_up is not None:
        both = np.concatenate([sdf_a, sdf_b], axis=1)
        i = np.argmin(both, axis=1)
        rows = np.flatnonzero(both[np.arange(up.size), i] < up)
        if rows.size:
            pts = np.concatenate([on_a, on_b], axis=1)[rows, i[rows]]
            near = _cylinder_projection(pts, a0[rows], ua[rows], la[rows], radius_a_mm)[0]
            w_up[rows] = np.where((i[rows] < on_a.shape[1])[:, None], pts, near)
    up = np.minimum(up, np.minimum(np.min(sdf_a, axis=1), np.min(sdf_b, axis=1)))
    todo = np.flatnonzero((up > 0.0) & (up - lo > _DONE_MM))
    if todo.size:
        # a rim whose centre is farther than its radius plus the best witness holds no
        # closest point
        centre_sdf = np.concatenate([sdf_a[todo, 1:], sdf_b[todo, 3:]], axis=1)
        radii = np.array([radius_a_mm, radius_a_mm, radius_b_mm, radius_b_mm])
        rims = centre_sdf - radii <= up[todo, None] + 1e-9
        lo_rim, up_rim, rim_tracked = _rim_search(
            frame[todo], la[todo], lb[todo], radius_a_mm, radius_b_mm, rims, track
        )
        if d_lo is not None and w_up is not None and rim_tracked is not None:
            better = lo_rim > lo[todo]
            d_lo[todo[better]] = rim_tracked[0][better]
            better = up_rim < up[todo]
            w_up[todo[better]] = rim_tracked[1][better]
        lo[todo] = np.maximum(lo[todo], lo_rim)
        up[todo] = np.minimum(up[todo], up_rim)
    touch = np.flatnonzero(~(lo > 0.0))
    if touch.size:
        sep_t = _separations_along(_DIRECTIONS, frame[touch], radius_a_mm, radius_b_mm, unit=True)
        sat = np.max(sep_t, axis=1)
        if d_lo is not None:
            better = sat > lo[touch]
            d_lo[touch[better]] = _DIRECTIONS[np.argmax(sep_t[better], axis=1)]
        lo[touch] = np.maximum(lo[touch], sat)
    lower[rest] = lo
    upper[rest] = up
    if best is not None and d_lo is not None and wit is not None and w_up is not None:
        best[rest] = d_lo
        wit[rest] = w_up
    return lower, np.maximum(upper, 0.0), _tracked(best, wit)


def _tracked(d: FloatArray | None, w: FloatArray | None) -> tuple[FloatArray, FloatArray] | None:
    """``(d, w)`` when both are tracked, else ``None``."""
    return None if d is None or w is None else (d, w)


def _cylinder_projection(
    x: FloatArray, e0: FloatArray, u: FloatArray, length: ArrayLike, radius_mm: ArrayLike
) -> tuple[FloatArray, FloatArray, FloatArray, FloatArray]:
    """The points of solid cylinders nearest points ``x`` (the point itself when inside):
    the axial coordinate clamped to the cylinder's length, the radial offset to its radius.

    ``x`` ``(..., 3)``; ``e0``, ``u`` (unit axis) broadcast against it, ``length`` and
    ``radius_mm`` against ``x``'s leading shape. Returns ``(y, on_axis, ax, rho)``: the
    nearest points, their foot on the axis, ``x``'s axial coordinate and its distance from
    the axis line.
    """
    rel = x - e0
    ax = _dot(rel, u)
    radial = rel - ax[..., None] * u
    rho = np.sqrt(_dot(radial, radial))
    on_axis = e0 + np.minimum(np.maximum(ax, 0.0), length)[..., None] * u
    y = on_axis + np.minimum(1.0, radius_mm / np.maximum(rho, 1e-300))[..., None] * radial
    return np.asarray(y, dtype=float), np.asarray(on_axis, dtype=float), ax, rho


def _keep_best(lo: FloatArray, d_lo: FloatArray, sep: FloatArray, dirs: FloatArray) -> None:
    """Where the best of ``sep`` ``(M, C)`` beats ``lo`` ``(M,)``, put its direction (of
    ``dirs`` ``(M, C, 3)``, normalised) in ``d_lo`` (in place; ``lo`` is left to the
    caller)."""
    i = np.argmax(sep, axis=1)
    rows = np.flatnonzero(sep[np.arange(lo.size), i] > lo)
    if rows.size:
        d = dirs[rows, i[rows]]
        d_lo[rows] = d / np.sqrt(_dot(d, d))[:, None]


def _rim_search(
    frame: FloatArray,
    la: FloatArray,
    lb: FloatArray,
    radius_a_mm: float,
    radius_b_mm: float,
    rims: FloatArray,
    track: bool = False,
) -> tuple[FloatArray, FloatArray, tuple[FloatArray, FloatArray] | None]:
    """Rims of each solid against the other: ``(lower, upper)`` ``(K,)`` (see the bracket),
    and when ``track`` ``(d, w)`` ``(K, 3)`` each (else ``None``): the unit direction of
    each ``lower`` and the point of ``A`` of each ``upper`` (a rim point of ``A``, or the
    point of ``A`` nearest a rim point of ``B``).

    ``rims`` (K, 4) bool selects the rims searched (``a0``, ``a1``, ``b0``, ``b1``; the
    others are too far to hold the closest point). The exact signed distance from the
    other cylinder at a rim point ``c + r (cos th e1 + sin th e2)`` needs only six
    numbers per rim (the axial coordinate and the squared distance from the other's
    end centre are first-degree trigonometric polynomials in ``th``), so each pass
    costs a few array operations.
    """
    k = frame.shape[0]
    lane, j = np.nonzero(rims)
    of_a = j < 2
    f = frame[lane]
    g = frame[lane[:, None], _RIM_TABLE[j]]  # (T, 4, 3): centre, normal, other's e0, axis
    centre, normal, o0, ou = g[:, 0], g[:, 1], g[:, 2], g[:, 3]
    radius = np.array([radius_a_mm, radius_a_mm, radius_b_mm, radius_b_mm])[j]
    o_rad = np.array([radius_b_mm, radius_b_mm, radius_a_mm, radius_a_mm])[j]
    o_len = np.stack([lb, lb, la, la], axis=1)[lane, j]
    helper = np.where((np.abs(normal[:, 0]) < 0.9)[:, None], _X_AXIS, _Y_AXIS)
    e1 = _cross3(normal, helper)
    e1 /= np.sqrt(_dot(e1, e1))[:, None]
    e2 = _cross3(normal, e1)
    w = centre - o0
    basis = np.stack([w, e1, e2], axis=1)  # (T, 3, 3)
    s_coef = np.matmul(basis, ou[:, :, None])[..., 0]
    w_coef = np.matmul(basis, w[:, :, None])[..., 0]
    # axial coordinate s = s0 + sc cos + ss sin; |rel|^2 = q0 + qc cos + qs sin
    s0 = s_coef[:, 0:1]
    sc = (radius * s_coef[:, 1])[:, None]
    ss = (radius * s_coef[:, 2])[:, None]
    q0 = (w_coef[:, 0] + radius**2)[:, None]
    qc = (2.0 * radius * w_coef[:, 1])[:, None]
    qs = (2.0 * radius * w_coef[:, 2])[:, None]
    o_len2 = o_len[:, None]
    o_rad2 = o_rad[:, None]

    def sdf(c: FloatArray, sn: FloatArray) -> FloatArray:
        ax = s0 + sc * c + ss * sn
        rho = np.sqrt(np.maximum(q0 + qc * c + qs * sn - ax * ax, 0.0))
        dr = rho - o_rad2
        ds = np.maximum(-ax, ax - o_len2)
        return np.asarray(
            np.hypot(np.maximum(dr, 0.0), np.maximum(ds, 0.0))
            + np.minimum(np.maximum(dr, ds), 0.0),
            dtype=float,
        )

    rows = np.arange(lane.size)
    best = np.argmin(sdf(_RIM_COS[None, :], _RIM_SIN[None, :]), axis=1)
    c, sn = _RIM_COS[best], _RIM_SIN[best]
    for zc, zs in _RIM_ZOOMS:
        cz = c[:, None] * zc - sn[:, None] * zs
        sz = sn[:, None] * zc + c[:, None] * zs
        fz = sdf(cz, sz)
        best = np.argmin(fz, axis=1)
        c, sn = cz[rows, best], sz[rows, best]
    # one parabolic step through the last pass's best sample and its neighbours
    mid = np.minimum(np.maximum(best, 1), _RIM_ZOOM - 2)
    f_lo, f_mid, f_hi = fz[rows, mid - 1], fz[rows, mid], fz[rows, mid + 1]
    curv = f_lo - 2.0 * f_mid + f_hi
    h = _RIM_STEP_LAST * ((mid - best) + 0.5 * (f_lo - f_hi) / np.where(curv > 0.0, curv, np.inf))
    h = np.minimum(np.maximum(h, -_RIM_STEP_LAST), _RIM_STEP_LAST)
    ch, sh = np.cos(h), np.sin(h)
    cos2 = np.stack([c, c * ch - sn * sh], axis=1)  # (T, 2): the best sample, the vertex
    sin2 = np.stack([sn, sn * ch + c * sh], axis=1)
    x = centre[:, None] + radius[:, None, None] * (
        cos2[..., None] * e1[:, None] + sin2[..., None] * e2[:, None]
    )
    # projection onto the other cylinder (on its rim when both clamps act)
    o0_, ou_ = o0[:, None], ou[:, None]
    y, on_axis, ax, rho = _cylinder_projection(x, o0_, ou_, o_len[:, None], o_rad[:, None])
    gap = x - y
    inside = (rho <= o_rad[:, None]) & (ax >= 0.0) & (ax <= o_len[:, None])
    dist = np.where(inside, 0.0, np.sqrt(_dot(gap, gap)))
    d_proj = np.where(of_a, -1.0, 1.0)[:, None, None] * gap  # directions point from A to B
    d_tan = _cross3(_cross3(normal[:, None], x - centre[:, None]), _cross3(ou_, y - on_axis))
    d_tan *= np.where(_dot(d_tan, d_proj) < 0.0, -1.0, 1.0)[..., None]
    dirs = np.concatenate([d_proj, d_tan], axis=1)
    sep = _separations_along(dirs, f, radius_a_mm, radius_b_mm)
    lower = np.full((k, 4), -np.inf)
    upper = np.full((k, 4), np.inf)
    lower[lane, j] = np.max(sep, axis=1)
    upper[lane, j] = np.min(dist, axis=1)
    tracked: tuple[FloatArray, FloatArray] | None = None
    if track:
        d_t = dirs[rows, np.argmax(sep, axis=1)]
        d_t = d_t / np.maximum(np.sqrt(_dot(d_t, d_t)), 1e-300)[:, None]
        w_t = np.where(of_a[:, None, None], x, y)[rows, np.argmin(dist, axis=1)]
        per_d = np.full((k, 4, 3), np.nan)
        per_w = np.full((k, 4, 3), np.nan)
        per_d[lane, j] = d_t
        per_w[lane, j] = w_t
        lanes = np.arange(k)
        tracked = (
            np.asarray(per_d[lanes, np.argmax(lower, axis=1)], dtype=float),
            np.asarray(per_w[lanes, np.argmin(upper, axis=1)], dtype=float),
        )
    return np.max(lower, axis=1), np.min(upper, axis=1), tracked


# -------------------------------------------------------------------------- capsules


def segment_segment_distance_mm(
    p0_mm: ArrayLike, p1_mm: ArrayLike, q0_mm: ArrayLike, q1_mm: ArrayLike
) -> FloatArray:
    """Exact closest distance between segments ``p0 -> p1`` and ``q0 -> q1`` (``(..., 3)``).

    Ericson, *Real-Time Collision Detection*, 5.1.9, vectorised (parallel and
    degenerate segments handled).
    """
    p0 = np.asarray(p0_mm, dtype=float)
    p1 = np.asarray(p1_mm, dtype=float)
    q0 = np.asarray(q0_mm, dtype=float)
    q1 = np.asarray(q1_mm, dtype=float)
    d1 = p1 - p0
    d2 = q1 - q0
    r = p0 - q0
    a = _dot(d1, d1)
    e = _dot(d2, d2)
    f = _dot(d2, r)
    c = _dot(d1, r)
    b = _dot(d1, d2)
    a_ok = a > _EPS
    e_ok = e > _EPS
    a_safe = np.where(a_ok, a, 1.0)
    e_safe = np.where(e_ok, e, 1.0)
    denom = a * e - b * b
    general = denom > 1e-12 * a * e
    s = np.where(general, (b * f - c * e) / np.where(general, denom, 1.0), 0.0)
    s = np.minimum(np.maximum(s, 0.0), 1.0)
    t = (b * s + f) / e_safe
    s = np.where(t < 0.0, -c / a_safe, np.where(t > 1.0, (b - c) / a_safe, s))
    s = np.minimum(np.maximum(s, 0.0), 1.0)
    t = np.minimum(np.maximum(t, 0.0), 1.0)
    # degenerate segments (points)
    s = np.where(a_ok, np.where(e_ok, s, np.minimum(np.maximum(-c / a_safe, 0.0), 1.0)), 0.0)
    t = np.where(e_ok, np.where(a_ok, t, np.minimum(np.maximum(f / e_safe, 0.0), 1.0)), 0.0)
    diff = r + s[..., None] * d1 - t[..., None] * d2
    return _norm(diff)


ROD_PAIRS = np.array([(i, j) for i in range(6) for j in range(i + 1, 6)], dtype=int)
"""The 15 rod pairs ``(i, j)``, ``i < j``, 0-based, in the order of :func:`rod_capsule_gaps_mm`."""


def rod_capsule_gaps_mm(
    base_joints_mm: ArrayLike, platform_joints_base_mm: ArrayLike, rod_diameter_mm: float
) -> FloatArray:
    """Surface gaps between the six rods modelled as capsules, for every pair.

    Parameters
    ----------
    base_joints_mm : (6, 3) float
        Rod start points (base hinge centres), base frame.
    platform_joints_base_mm : (N, 6, 3) float
        Rod end points (platform hinge centres) in the base frame.
    rod_diameter_mm : float

    Returns
    -------
    (N, 15) float
        Axis-to-axis distance minus the diameter, pair order :data:`ROD_PAIRS`.
        Negative: the rods interpenetrate by that much.
    """
    b = np.asarray(base_joints_mm, dtype=float).reshape(6, 3)
    p = np.asarray(platform_joints_base_mm, dtype=float).reshape(-1, 6, 3)
    return rod_capsule_gaps_from_rods_mm(b, p - b[None], rod_diameter_mm)


_PI, _PJ = ROD_PAIRS[:, 0], ROD_PAIRS[:, 1]
# flat (k * 12 + l) indices into [q_k . q_l | q_k . B_l] for a, e, b, qb_ii, qb_ij, qb_ji, qb_jj
_GATHER = (
    _PI * 12 + _PI,
    _PJ * 12 + _PJ,
    _PI * 12 + _PJ,
    _PI * 12 + 6 + _PI,
    _PI * 12 + 6 + _PJ,
    _PJ * 12 + 6 + _PI,
    _PJ * 12 + 6 + _PJ,
)
_GATHER_ALL = np.concatenate(_GATHER)


def rod_capsule_gaps_from_rods_mm(
    base_joints_mm: FloatArray, rods_mm: FloatArray, rod_diameter_mm: float
) -> FloatArray:
    """:func:`rod_capsule_gaps_mm` from the rod vectors ``q_i = P_i - B_i`` ``(N, 6, 3)``.

    The fast kernel: the Ericson closest-point parameters need only the dot
    products of rods and base offsets, so everything is computed from the Gram
    matrix ``q_k . q_l`` and ``q_k . B_l`` -- a few ``(N, 15)`` scalar operations.
    Rods have lengths >= the rod minimum, so no segment is degenerate.
    """
    base = np.asarray(base_joints_mm, dtype=float)
    q = np.asarray(rods_mm, dtype=float)
    n = q.shape[0]
    # one (N, 6, 12) product gives q_k . q_l and q_k . B_l
    right = np.empty((n, 3, 12))
    right[:, :, :6] = q.transpose(0, 2, 1)
    right[:, :, 6:] = base.T
    gathered = (q @ right).reshape(n, 72)[:, _GATHER_ALL]
    a, e, bb, qbii, qbij, qbji, qbjj = np.split(gathered, 7, axis=1)
    c = qbii - qbij  # d1 . r, r = B_i - B_j
    f = qbji - qbjj  # d2 . r
    rvec = base[_PI] - base[_PJ]
    rr = (rvec * rvec).sum(axis=1)
    denom = a * e - bb * bb
    general = denom > 1e-12 * a * e
    s = (bb * f - c * e) / np.where(general, denom, np.inf)
    np.clip(s, 0.0, 1.0, out=s)
    t = (bb * s + f) / e
    s = np.where(t < 0.0, -c / a, np.where(t > 1.0, (bb - c) / a, s))
    np.clip(s, 0.0, 1.0, out=s)
    np.clip(t, 0.0, 1.0, out=t)
    d2 = rr + s * (a * s - 2.0 * bb * t + 2.0 * c) + t * (e * t - 2.0 * f)
    return np.asarray(np.sqrt(np.maximum(d2, 0.0)) - rod_diameter_mm, dtype=float)


# -------------------------------------------------- rods and rings against obstacles


def capsule_sphere_clearance_mm(
    a_mm: ArrayLike,
    b_mm: ArrayLike,
    capsule_radius_mm: float,
    centers_mm: ArrayLike,
    radii_mm: ArrayLike,
) -> FloatArray:
    """Exact signed clearance of capsules from spheres.

    A capsule is the set of points within ``capsule_radius_mm`` of its segment, a
    sphere the ball around its centre, so the clearance is the exact segment-centre
    distance minus both radii (exact inside as well: minus the overlap depth).

    Parameters
    ----------
    a_mm, b_mm : (..., 3) float
        Segment end points (e.g. ``(N, 6, 3)``: six rods at ``N`` poses), base frame.
    capsule_radius_mm : float
    centers_mm : (K, 3) float
    radii_mm : (K,) float

    Returns
    -------
    (..., K) float
    """
    a = np.asarray(a_mm, dtype=float)
    b = np.asarray(b_mm, dtype=float)
    c = np.asarray(centers_mm, dtype=float).reshape(-1, 3)
    r = np.asarray(radii_mm, dtype=float).reshape(-1)
    d = segment_point_distance_mm(a[..., None, :], b[..., None, :], c)
    return np.asarray(d - r - float(capsule_radius_mm), dtype=float)


def segment_convex_minimum_mm(
    a_mm: FloatArray,
    b_mm: FloatArray,
    sdf: Callable[[FloatArray], FloatArray],
    iterations: int = 48,
) -> FloatArray:
    """Certified lower bound of ``min_t sdf(a + t (b - a))`` for a convex 1-Lipschitz ``sdf``.

    The signed distance of a convex solid is convex and 1-Lipschitz, so along a
    segment it is convex and ``|b - a|``-Lipschitz in ``t``. Golden-section search
    keeps the minimiser inside a bracket of width ``w = 0.618**iterations``; the
    value returned is the best evaluated value minus ``|b - a| w`` (with the
    default 48 iterations ``w < 1e-10``: below 1e-7 mm for a 1 m segment), so it is
    never above the true minimum and at most that much below it.

    Parameters
    ----------
    a_mm, b_mm : (M, 3) float
    sdf : callable ``(M, 3) -> (M,)``
        Signed distance of the points (row ``i`` belongs to segment ``i``).

    Returns
    -------
    (M,) float
    """
    m = a_mm.shape[0]
    ab = b_mm - a_mm
    length = _norm(ab)

    def f(t: FloatArray) -> FloatArray:
        return sdf(a_mm + t[:, None] * ab)

    lo = np.zeros(m)
    hi = np.ones(m)
    x1 = hi - _GOLDEN * (hi - lo)
    x2 = lo + _GOLDEN * (hi - lo)
    f1, f2 = f(x1), f(x2)
    for _ in range(iterations):
        left = f1 <= f2
        # keep [lo, x2] (new x2 = old x1) or [x1, hi] (new x1 = old x2): one new value each
        hi = np.where(left, x2, hi)
        lo = np.where(left, lo, x1)
        new_x = np.where(left, hi - _GOLDEN * (hi - lo), lo + _GOLDEN * (hi - lo))
        f_new = f(new_x)
        x1, x2, f1, f2 = (
            np.where(left, new_x, x2),
            np.where(left, x1, new_x),
            np.where(left, f_new, f2),
            np.where(left, f1, f_new),
        )
    ends = np.minimum(f(np.zeros(m)), f(np.ones(m)))
    best = np.minimum(np.minimum(f1, f2) - length * (hi - lo), ends)
    return np.asarray(best, dtype=float)


def capsule_cylinder_clearance_mm(
    a_mm: ArrayLike,
    b_mm: ArrayLike,
    capsule_radius_mm: float,
    e0_mm: ArrayLike,
    e1_mm: ArrayLike,
    cylinder_radius_mm: float,
    refine_below_mm: float = np.inf,
) -> FloatArray:
    """Signed clearance of capsules from solid (capped) cylinders, tight where it matters.

    The clearance is ``min_t sd_C(a + t (b - a)) - capsule_radius``: exact (to
    1e-7 mm, :func:`segment_convex_minimum_mm`) whenever the capsule and the
    cylinder are apart; when they overlap it is minus the deepest penetration of
    the capsule's axis (at most the true penetration depth, and negative exactly
    when they overlap). Pairs whose cheap bound -- the segment-segment distance of
    the capsule's and the cylinder's axes minus both radii, a lower bound because
    the cylinder lies inside the capsule around its axis -- is ``>= refine_below_mm``
    keep that bound (it is then at least ``refine_below_mm``).

    Parameters
    ----------
    a_mm, b_mm : (M, 3) float
        Capsule segment ends, base frame.
    capsule_radius_mm : float
    e0_mm, e1_mm : (M, 3) or (3,) float
        End-disc centres of the cylinders.
    cylinder_radius_mm : float
    refine_below_mm : float
        Refine (exactly) only the pairs whose bound is below this.

    Returns
    -------
    (M,) float
    """
    a = np.asarray(a_mm, dtype=float).reshape(-1, 3)
    b = np.asarray(b_mm, dtype=float).reshape(-1, 3)
    m = a.shape[0]
    e0 = np.broadcast_to(np.asarray(e0_mm, dtype=float).reshape(-1, 3), (m, 3))
    e1 = np.broadcast_to(np.asarray(e1_mm, dtype=float).reshape(-1, 3), (m, 3))
    out = segment_segment_distance_mm(a, b, e0, e1) - cylinder_radius_mm - capsule_radius_mm
    out = np.asarray(out, dtype=float)
    near = np.flatnonzero(out < refine_below_mm)
    if near.size:
        c0, c1 = e0[near], e1[near]

        def sdf(pts: FloatArray) -> FloatArray:
            return point_cylinder_clearance_mm(pts, c0, c1, cylinder_radius_mm)

        out[near] = segment_convex_minimum_mm(a[near], b[near], sdf) - capsule_radius_mm
    return out


def point_torus_clearance_mm(
    points_mm: ArrayLike,
    center_mm: ArrayLike,
    normal: ArrayLike,
    ring_radius_mm: float,
    tube_radius_mm: float,
) -> FloatArray:
    """Exact signed distance of points from solid tori (broadcast over ``(..., 3)``).

    The torus is every point within ``tube_radius_mm`` of its centre circle (radius
    ``ring_radius_mm`` in the plane through ``center_mm`` normal to the unit
    ``normal``), so its signed distance is ``sqrt((rho - R)^2 + h^2) - tube`` with
    ``h`` the height above the plane and ``rho`` the in-plane distance from the
    centre: exact inside and outside.
    """
    p = np.asarray(points_mm, dtype=float)
    c = np.asarray(center_mm, dtype=float)
    n = np.asarray(normal, dtype=float)
    rel = p - c
    h = _dot(rel, n)
    rho = _norm(rel - h[..., None] * n)
    return np.asarray(np.hypot(rho - ring_radius_mm, h) - tube_radius_mm, dtype=float)


RING_CHORDS = 64
"""Chords of the polygon standing in for a ring's centre circle (torus-cylinder bound)."""


def ring_sagitta_mm(ring_radius_mm: float, chords: int = RING_CHORDS) -> float:
    """Largest distance of a circle from its inscribed ``chords``-gon: ``R (1 - cos(pi / n))``."""
    return float(ring_radius_mm * (1.0 - np.cos(np.pi / chords)))


def torus_cylinder_clearance_mm(
    center_mm: ArrayLike,
    axis_u: ArrayLike,
    axis_v: ArrayLike,
    ring_radius_mm: float,
    tube_radius_mm: float,
    e0_mm: ArrayLike,
    e1_mm: ArrayLike,
    cylinder_radius_mm: float,
    chords: int = RING_CHORDS,
    refine_below_mm: float = np.inf,
) -> FloatArray:
    """Conservative lower bound of the signed clearance of solid tori from solid cylinders.

    A torus is its centre circle grown by the tube radius. The circle is replaced by
    its inscribed ``chords``-gon; every point of the circle lies within the sagitta
    ``s = R (1 - cos(pi / chords))`` of one chord, so
    ``clearance >= min_k capsule_clearance(chord_k, tube) - s``
    (:func:`capsule_cylinder_clearance_mm` per chord). The value returned is that
    bound: never above the true clearance and at most ``2 s`` (0.36 mm for
    R = 150 mm, 64 chords) plus 1e-7 mm below it (each chord point is also within
    ``s`` of the circle); negative whenever the bodies overlap.

    Parameters
    ----------
    center_mm : (N, 3) float
        Ring centres.
    axis_u, axis_v : (N, 3) float
        Orthonormal in-plane axes of each ring.
    ring_radius_mm, tube_radius_mm : float
    e0_mm, e1_mm : (N, 3) or (3,) float
        Cylinder end-disc centres.
    cylinder_radius_mm : float

    Returns
    -------
    (N,) float
    """
    c = np.asarray(center_mm, dtype=float).reshape(-1, 3)
    n = c.shape[0]
    u = np.broadcast_to(np.asarray(axis_u, dtype=float).reshape(-1, 3), (n, 3))
    v = np.broadcast_to(np.asarray(axis_v, dtype=float).reshape(-1, 3), (n, 3))
    theta = 2.0 * np.pi * np.arange(chords + 1) / chords
    pts = c[:, None, :] + ring_radius_mm * (
        np.cos(theta)[None, :, None] * u[:, None, :] + np.sin(theta)[None, :, None] * v[:, None, :]
    )
    a = pts[:, :-1].reshape(-1, 3)
    b = pts[:, 1:].reshape(-1, 3)
    e0 = np.broadcast_to(np.asarray(e0_mm, dtype=float).reshape(-1, 3), (n, 3))
    e1 = np.broadcast_to(np.asarray(e1_mm, dtype=float).reshape(-1, 3), (n, 3))
    e0r = np.repeat(e0, chords, axis=0)
    e1r = np.repeat(e1, chords, axis=0)
    s = ring_sagitta_mm(ring_radius_mm, chords)
    per_chord = capsule_cylinder_clearance_mm(
        a, b, tube_radius_mm, e0r, e1r, cylinder_radius_mm, refine_below_mm + s
    )
    return np.asarray(per_chord.reshape(n, chords).min(axis=1) - s, dtype=float)
