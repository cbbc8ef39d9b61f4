"""The certificate's geometric kernels, from first principles (independent of collision.py).

Every kernel is vectorised over a leading batch axis and returns a *signed clearance*
in mm that never overstates the true one (floating-point rounding aside):

* :func:`capped_cylinder_sdf_mm`, :func:`segment_distance_mm`,
  :func:`point_torus_distance_mm`: exact closed forms.
* :func:`convex_clearance_mm`: two capped cylinders (a segment is a cylinder of
  radius 0, so rods are covered too). GJK on the Minkowski difference ``K = A - B``
  with the cylinders' exact support functions. Each iteration gives a primal point
  ``x`` of ``K`` (``|x|`` >= the distance) and, from the support point ``s`` in the
  direction ``-x``, the dual value ``x.s / |x|`` which is a *lower bound* of the
  signed distance for any ``x`` (for every unit ``d``, ``min_K d.k`` is at most the
  distance when the solids are apart and at most minus the penetration depth when
  they overlap). The kernel reports the best dual value, iterating until
  ``|x| - x.s/|x| <= tol_mm`` (default 1e-4 mm): exact within ``tol_mm`` when the
  solids are apart. When they touch or overlap, it reports the larger of the dual
  values and a separating-axis bound over a fixed set of directions (a
  conservative negative figure, exact for coaxial and side-by-side contact).
* :func:`circle_solid_clearance_mm`: a ring's centre line (a circle) against a
  solid given by its signed distance, by hierarchical Lipschitz bounds: on an arc
  of length ``ell`` with end values ``f_a``, ``f_b`` a 1-Lipschitz function is at
  least ``(f_a + f_b - ell) / 2``; arcs that may hold a value below the best
  sample are subdivided twice (branch and bound). Never above the minimum; within
  :func:`circle_bound_slack_mm` of it (0.011 mm for a 450 mm ring; more along long
  flat stretches of the distance, see there).
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np
from numpy.typing import ArrayLike

from planning.units import FloatArray

GJK_TOL_MM = 1e-4
"""Default gap ``upper - lower`` at which the GJK distance stops (mm)."""
GJK_MAX_ITER = 100
"""Iteration cap; a lane still open then reports its best lower bound (still safe)."""
SAT_BELOW_MM = 1e-3
"""Pairs apart whose GJK lower bound is below this also get the separating-axis bound
(:func:`convex_clearance_mm`): near contact the dual can be ``GJK_TOL_MM`` loose."""


def capped_cylinder_sdf_mm(
    local_points_mm: ArrayLike, radius_mm: float, z_min_mm: float, z_max_mm: float
) -> FloatArray:
    """Exact signed distance to a solid capped cylinder about the local z axis.

    Parameters
    ----------
    local_points_mm : (..., 3) float
        Points in the cylinder's frame (axis = local z through the origin).
    radius_mm, z_min_mm, z_max_mm : float
        The solid is ``x^2 + y^2 <= r^2, z_min <= z <= z_max``.

    Returns
    -------
    (...,) float
        Negative inside (minus the depth), zero on the surface, positive outside.
    """
    x = np.asarray(local_points_mm, dtype=float)
    radial = np.hypot(x[..., 0], x[..., 1]) - radius_mm
    axial = np.maximum(z_min_mm - x[..., 2], x[..., 2] - z_max_mm)
    outside = np.hypot(np.maximum(radial, 0.0), np.maximum(axial, 0.0))
    inside = np.minimum(np.maximum(radial, axial), 0.0)
    return np.asarray(outside + inside, dtype=float)


def point_torus_distance_mm(
    local_points_mm: ArrayLike, ring_radius_mm: float, tube_radius_mm: float
) -> FloatArray:
    """Exact signed distance to a solid torus in the local plane z = 0, centred at the origin.

    Parameters
    ----------
    local_points_mm : (..., 3) float
        Points in the ring's frame.
    ring_radius_mm, tube_radius_mm : float
        Centre-line radius and tube radius.

    Returns
    -------
    (...,) float
    """
    x = np.asarray(local_points_mm, dtype=float)
    radial = np.hypot(x[..., 0], x[..., 1]) - ring_radius_mm
    return np.asarray(np.hypot(radial, x[..., 2]) - tube_radius_mm, dtype=float)


def _dot(a: FloatArray, b: FloatArray) -> FloatArray:
    return np.asarray(np.einsum("...i,...i->...", a, b), dtype=float)


def closest_points(
    p1: FloatArray, q1: FloatArray, p2: FloatArray, q2: FloatArray
) -> tuple[FloatArray, FloatArray, FloatArray]:
    """Closest points of segments ``p1 q1`` and ``p2 q2`` and their distance, ``(..., 3)``.

    Clamped parameters (Ericson, *Real-Time Collision Detection*, 5.1.9); segments
    must have non-zero length.
    """
    d1 = q1 - p1
    d2 = q2 - p2
    r = p1 - p2
    a = _dot(d1, d1)
    e = _dot(d2, d2)
    f = _dot(d2, r)
    c = _dot(d1, r)
    b = _dot(d1, d2)
    denom = a * e - b * b
    parallel = denom <= 1e-12 * a * e
    s = np.where(parallel, 0.0, np.clip((b * f - c * e) / np.where(parallel, 1.0, denom), 0, 1))
    t = (b * s + f) / e
    low = t < 0.0
    high = t > 1.0
    s = np.where(low, np.clip(-c / a, 0.0, 1.0), s)
    s = np.where(high, np.clip((b - c) / a, 0.0, 1.0), s)
    t = np.clip(t, 0.0, 1.0)
    c1 = p1 + s[..., None] * d1
    c2 = p2 + t[..., None] * d2
    return c1, c2, np.asarray(np.linalg.norm(c1 - c2, axis=-1), dtype=float)


def segment_distance_mm(
    p1: FloatArray, q1: FloatArray, p2: FloatArray, q2: FloatArray
) -> FloatArray:
    """Exact distance between segments ``p1 q1`` and ``p2 q2``, batched over ``(..., 3)``."""
    return closest_points(p1, q1, p2, q2)[2]


def point_segment_distance_mm(points: FloatArray, p: FloatArray, q: FloatArray) -> FloatArray:
    """Exact distance of points to segments ``p q`` (broadcast over ``(..., 3)``)."""
    d = q - p
    t = np.clip(_dot(points - p, d) / np.maximum(_dot(d, d), 1e-300), 0.0, 1.0)
    return np.asarray(np.linalg.norm(points - (p + t[..., None] * d), axis=-1), dtype=float)


# --------------------------------------------------------------------------------------
# convex distance of two capped cylinders (GJK with a dual lower bound)
# --------------------------------------------------------------------------------------


def cylinder_support_mm(
    e0: FloatArray, e1: FloatArray, radius_mm: FloatArray, v: FloatArray
) -> FloatArray:
    """Support point ``argmax_{x in C} v.x`` of capped cylinders, ``(M, 3)``.

    ``e0``, ``e1`` (M, 3) end-disc centres, ``radius_mm`` (M,) (0: a segment), ``v``
    (M, 3) any non-zero direction.
    """
    axis = e1 - e0
    u = axis / np.linalg.norm(axis, axis=-1, keepdims=True)
    end = np.where((_dot(v, e1) > _dot(v, e0))[:, None], e1, e0)
    perp = v - _dot(v, u)[:, None] * u
    # twice: for ``v`` nearly along the axis one pass leaves a residual component along
    # ``u`` as large as the rest, and the scaled point would leave the rim plane
    perp = perp - _dot(perp, u)[:, None] * u
    pn = np.linalg.norm(perp, axis=-1)
    ok = pn > 1e-14 * np.maximum(np.linalg.norm(v, axis=-1), 1e-300)
    scale = np.where(ok, radius_mm / np.where(ok, pn, 1.0), 0.0)
    return np.asarray(end + scale[:, None] * perp, dtype=float)


def cylinder_support_value_mm(
    e0: FloatArray, e1: FloatArray, radius_mm: FloatArray | float, d: FloatArray
) -> FloatArray:
    """Support function ``max_{x in C} d.x`` for unit ``d`` (..., 3).

    The rim term is ``radius |d x u|`` (``u`` the unit axis): the cross product keeps
    its accuracy for ``d`` nearly along the axis, where ``sqrt(1 - (d.u)^2)`` loses
    half its digits (an error of ~1e-8 relative, either way)."""
    axis = e1 - e0
    u = axis / np.linalg.norm(axis, axis=-1, keepdims=True)
    d, u = np.broadcast_arrays(d, u)
    perp = np.linalg.norm(np.cross(d, u), axis=-1)
    return np.asarray(
        np.maximum(np.sum(d * e0, axis=-1), np.sum(d * e1, axis=-1)) + radius_mm * perp,
        dtype=float,
    )


def _fibonacci_sphere(n: int) -> FloatArray:
    k = np.arange(n) + 0.5
    polar = np.arccos(1.0 - 2.0 * k / n)
    azimuth = np.pi * (1.0 + np.sqrt(5.0)) * k
    return np.stack(
        [np.cos(azimuth) * np.sin(polar), np.sin(azimuth) * np.sin(polar), np.cos(polar)], axis=-1
    )


_SAT_DIRECTIONS = _fibonacci_sphere(64)


def separating_axis_clearance_mm(
    a0: FloatArray, a1: FloatArray, ra: FloatArray, b0: FloatArray, b1: FloatArray, rb: FloatArray
) -> FloatArray:
    """Separating-axis lower bound of the signed clearance of cylinder pairs ``(M,)``.

    For every unit direction ``d``, ``min_B d.x - max_A d.x`` is at most the
    distance between the solids (and at most minus the depth when they overlap);
    the maximum over both axes, their cross product, the closest-point direction of
    the axes and 64 fixed directions is a valid lower bound, exact for coaxial
    end-to-end and side-by-side contact.
    """
    m = a0.shape[0]
    ua, ub = a1 - a0, b1 - b0
    ca, cb, _ = closest_points(a0, a1, b0, b1)
    cands = [ub, -ub, ua, -ua, _cross(ua, ub), -_cross(ua, ub), cb - ca]
    d = np.concatenate(
        [np.stack(cands, axis=1), np.broadcast_to(_SAT_DIRECTIONS, (m, *_SAT_DIRECTIONS.shape))],
        axis=1,
    )
    norm = np.linalg.norm(d, axis=-1, keepdims=True)
    ok = norm[..., 0] > 1e-12
    d = d / np.where(norm > 1e-12, norm, 1.0)
    sep = -cylinder_support_value_mm(
        b0[:, None], b1[:, None], np.asarray(rb)[:, None], -d
    ) - cylinder_support_value_mm(a0[:, None], a1[:, None], np.asarray(ra)[:, None], d)
    return np.asarray(np.max(np.where(ok, sep, -np.inf), axis=1), dtype=float)


_EDGES = np.array([(0, 3), (1, 3), (2, 3)])  # the sub-simplices that hold the new vertex 3
_FACES = np.array([(1, 2, 3), (0, 2, 3), (0, 1, 3), (0, 1, 2)])  # face f is opposite vertex f
_NEW_FACES = 3  # the first three faces hold vertex 3; the last (old simplex) only for "inside"


def _cross(a: FloatArray, b: FloatArray) -> FloatArray:
    """``a x b`` over the last axis (faster than ``np.cross`` for small batches)."""
    return np.stack(
        [
            a[..., 1] * b[..., 2] - a[..., 2] * b[..., 1],
            a[..., 2] * b[..., 0] - a[..., 0] * b[..., 2],
            a[..., 0] * b[..., 1] - a[..., 1] * b[..., 0],
        ],
        axis=-1,
    )


def _closest_on_tetrahedron(
    t: FloatArray,
) -> tuple[FloatArray, FloatArray, FloatArray]:
    """Closest point to the origin of ``conv(t)``, ``t`` (M, 4, 3), possibly degenerate.

    ``t[:, 3]`` is GJK's new support point and ``t[:, :3]`` the previous simplex, whose
    closest point is farther than some point of the segment to the new one, so the
    new closest point lies on a sub-simplex holding vertex 3: only those are searched
    (when none is closer, the caller sees no progress and stops).

    Returns
    -------
    x : (M, 3) float
        The closest point (the origin itself when it lies inside).
    simplex : (M, 3, 3) float
        Three vertices (repeats allowed) whose hull contains ``x``.
    inside : (M,) bool
        The origin lies in the (non-degenerate) tetrahedron.
    """
    m = t.shape[0]
    p = t[:, _EDGES[:, 0]]
    q = t[:, _EDGES[:, 1]]
    d = q - p
    dd = _dot(d, d)
    s = np.where(dd > 0.0, np.clip(-_dot(p, d) / np.where(dd > 0.0, dd, 1.0), 0.0, 1.0), 0.0)
    edge_pts = p + s[..., None] * d  # (M, 6, 3)
    edge_dist = _dot(edge_pts, edge_pts)

    a = t[:, _FACES[:, 0]]
    b = t[:, _FACES[:, 1]]
    c = t[:, _FACES[:, 2]]
    n = _cross(b - a, c - a)  # (M, 4, 3)
    nn = _dot(n, n)
    scale2 = np.maximum(_dot(b - a, b - a), _dot(c - a, c - a))
    good = nn > 1e-20 * scale2**2
    nn_safe = np.where(good, nn, 1.0)
    proj = n * (_dot(n, a) / nn_safe)[..., None]
    la = _dot(n, _cross(b - proj, c - proj)) / nn_safe
    lb = _dot(n, _cross(c - proj, a - proj)) / nn_safe
    lc = 1.0 - la - lb
    in_face = good & (la >= 0.0) & (lb >= 0.0) & (lc >= 0.0)
    face_dist = np.where(in_face, _dot(proj, proj), np.inf)[:, :_NEW_FACES]

    # origin inside: on the same side of every face as the opposite vertex
    opp = t  # face f is opposite vertex f
    side_v = _dot(n, opp - a)
    side_o = _dot(n, -a)
    volume_ok = np.abs(side_v) > 1e-12 * np.sqrt(np.maximum(nn, 1e-300)) * np.sqrt(scale2)
    inside = np.all(volume_ok & (side_v * side_o > 0.0), axis=1)

    n_edges = _EDGES.shape[0]
    all_dist = np.concatenate([edge_dist, face_dist], axis=1)  # (M, 6)
    k = np.argmin(all_dist, axis=1)
    rows = np.arange(m)
    is_face = k >= n_edges
    ke = np.minimum(k, n_edges - 1)
    kf = np.maximum(k - n_edges, 0)
    x = np.where(is_face[:, None], proj[rows, kf], edge_pts[rows, ke])
    e_simplex = np.stack([p[rows, ke], q[rows, ke], q[rows, ke]], axis=1)
    f_simplex = np.stack([a[rows, kf], b[rows, kf], c[rows, kf]], axis=1)
    simplex = np.where(is_face[:, None, None], f_simplex, e_simplex)
    x = np.where(inside[:, None], 0.0, x)
    return np.asarray(x, dtype=float), np.asarray(simplex, dtype=float), inside


def gjk_clearance_mm(
    a0: ArrayLike,
    a1: ArrayLike,
    ra: ArrayLike,
    b0: ArrayLike,
    b1: ArrayLike,
    rb: ArrayLike,
    tol_mm: float = GJK_TOL_MM,
    max_iter: int = GJK_MAX_ITER,
) -> tuple[FloatArray, FloatArray, FloatArray]:
    """GJK between capped cylinders: dual lower bound, primal upper bound, contact flag.

    Parameters
    ----------
    a0, a1, b0, b1 : (M, 3) float
        End-disc centres of the cylinders A and B (base frame, mm).
    ra, rb : (M,) or scalar float
        Radii (0: a segment).

    Returns
    -------
    lower_mm : (M,) float
        Best dual value: never above the signed distance.
    upper_mm : (M,) float
        Primal ``|x|``: never below the (unsigned) distance; 0 for touching/overlap.
    contact : (M,) bool
        The solids touch or overlap (``lower_mm`` is then only a conservative bound).
    """
    a0 = np.asarray(a0, dtype=float)
    m = a0.shape[0]
    a1 = np.asarray(a1, dtype=float)
    b0 = np.broadcast_to(np.asarray(b0, dtype=float), (m, 3))
    b1 = np.broadcast_to(np.asarray(b1, dtype=float), (m, 3))
    ra = np.broadcast_to(np.asarray(ra, dtype=float), (m,))
    rb = np.broadcast_to(np.asarray(rb, dtype=float), (m,))
    ca, cb, _ = closest_points(a0, a1, b0, b1)
    x = ca - cb  # a point of K = A - B (closest points of the axes); 0: axes meet, overlap
    simplex = np.repeat(x[:, None, :], 3, axis=1)
    lower = np.full(m, -np.inf)
    upper = np.linalg.norm(x, axis=1)
    contact = np.zeros(m, dtype=bool)
    active = np.arange(m)
    for _ in range(max_iter):
        if active.size == 0:
            break
        xa = x[active]
        xn = np.linalg.norm(xa, axis=1)
        touch = xn <= 1e-12
        s = cylinder_support_mm(a0[active], a1[active], ra[active], -xa) - cylinder_support_mm(
            b0[active], b1[active], rb[active], xa
        )
        # the dual value from the closed-form support function, not from the support
        # points: a support point off by rounding (direction nearly along an axis)
        # would make ``x.s`` overstate the separation
        d = xa / np.where(touch, 1.0, xn)[:, None]
        dual = -cylinder_support_value_mm(
            a0[active], a1[active], ra[active], -d
        ) - cylinder_support_value_mm(b0[active], b1[active], rb[active], d)
        lower[active] = np.where(touch, lower[active], np.maximum(lower[active], dual))
        upper[active] = xn
        done = touch | (xn - lower[active] <= tol_mm)
        contact[active[touch]] = True
        tet = np.concatenate([simplex[active], s[:, None, :]], axis=1)
        x_new, simp_new, inside = _closest_on_tetrahedron(tet)
        stalled = _dot(x_new, x_new) >= xn**2 * (1.0 - 1e-14)
        contact[active[inside & ~done]] = True
        upper[active[inside & ~done]] = 0.0
        keep = ~(done | inside | stalled)
        idx = active[keep]
        x[idx] = x_new[keep]
        simplex[idx] = simp_new[keep]
        active = idx
    return lower, upper, contact


def convex_clearance_mm(
    a0: ArrayLike,
    a1: ArrayLike,
    ra: ArrayLike,
    b0: ArrayLike,
    b1: ArrayLike,
    rb: ArrayLike,
    exact_below_mm: float = np.inf,
    tol_mm: float = GJK_TOL_MM,
) -> FloatArray:
    """Signed clearance of capped-cylinder pairs, never above the true one, ``(M,)``.

    Exact within ``tol_mm`` when the solids are apart (see module docstring); when
    they touch or overlap, a conservative negative (or zero) figure.

    Parameters
    ----------
    a0, a1, b0, b1 : (M, 3) float
        End-disc centres (mm, one common frame).
    ra, rb : (M,) or scalar float
        Radii in mm (0: a segment, e.g. a rod's axis).
    exact_below_mm : float
        Pairs whose axis-segment bound ``|axis_a - axis_b| - ra - rb`` (a valid lower
        bound when positive) is at least this are reported by that bound without
        running GJK (speed: far pairs do not need the exact figure).
    """
    a0 = np.asarray(a0, dtype=float).reshape(-1, 3)
    m = a0.shape[0]
    a1 = np.asarray(a1, dtype=float).reshape(-1, 3)
    b0 = np.ascontiguousarray(np.broadcast_to(np.asarray(b0, dtype=float), (m, 3)))
    b1 = np.ascontiguousarray(np.broadcast_to(np.asarray(b1, dtype=float), (m, 3)))
    ra = np.ascontiguousarray(np.broadcast_to(np.asarray(ra, dtype=float), (m,)))
    rb = np.ascontiguousarray(np.broadcast_to(np.asarray(rb, dtype=float), (m,)))
    cheap = segment_distance_mm(a0, a1, b0, b1) - ra - rb
    out = cheap.copy()
    near = np.flatnonzero(cheap < exact_below_mm)
    if near.size == 0:
        return np.asarray(out, dtype=float)
    lower, _, contact = gjk_clearance_mm(
        a0[near], a1[near], ra[near], b0[near], b1[near], rb[near], tol_mm=tol_mm
    )
    if np.any(contact):
        c = near[contact]
        sat = separating_axis_clearance_mm(a0[c], a1[c], ra[c], b0[c], b1[c], rb[c])
        lower[contact] = np.maximum(np.minimum(lower[contact], 0.0), sat)
    # within the GJK's gap of contact its dual can sit up to ``tol_mm`` under the distance,
    # 100 x the docking contact tolerance: for parallel faces a direction off the axis by
    # the iterate's lateral error e (|x| ~ the gap) loses r e / |x| (coaxial faces 2e-7 mm
    # apart read -8.8e-5 mm). The separating-axis candidates (both axes, their cross
    # product, the axes' closest-point direction) are exact for such contacts; any
    # direction's separation is a lower bound, so the larger of the two stays one.
    close = np.flatnonzero(~np.asarray(contact, dtype=bool) & (lower < SAT_BELOW_MM))
    if close.size:
        c = near[close]
        sat = separating_axis_clearance_mm(a0[c], a1[c], ra[c], b0[c], b1[c], rb[c])
        lower[close] = np.maximum(lower[close], sat)
    out[near] = lower
    return np.asarray(out, dtype=float)


# --------------------------------------------------------------------------------------
# ring centre line (a circle) against a solid
# --------------------------------------------------------------------------------------

CIRCLE_SAMPLES = (128, 32, 32)
"""Arcs per level of :func:`circle_solid_clearance_mm` (the circle, then each refined arc)."""
CIRCLE_MAX_ARCS = 64
"""Most arcs refined per circle and level (those with the lowest bounds)."""


def circle_bound_slack_mm(radius_mm: float, level: int = 2) -> float:
    """Half the arc length of ``level`` of :func:`circle_solid_clearance_mm`, mm.

    The bound is within the level-2 figure of the minimum (0.011 mm for a 450 mm
    ring, 0.0036 mm for 150 mm) unless more than ``CIRCLE_MAX_ARCS`` arcs of a level
    could hold it, i.e. along a flat stretch of the distance: longer than
    64 / 4096 of the circle (44 mm of a 450 mm ring, e.g. under a flat end face),
    within the level-1 figure (0.35 mm, 0.12 mm); longer than half the circle (a
    circle coaxial with the solid), within the level-0 figure (11 mm, 3.7 mm).
    Circles whose level-0 bound is at least ``exact_below_mm`` keep it (level 0).
    """
    arcs = float(np.prod(CIRCLE_SAMPLES[: level + 1]))
    return float(np.pi * radius_mm / arcs)


def circle_solid_clearance_mm(
    sdf: Callable[[FloatArray, np.ndarray], FloatArray],
    centres_mm: FloatArray,
    axis_x: FloatArray,
    axis_y: FloatArray,
    radius_mm: float,
    exact_below_mm: float = 20.0,
) -> FloatArray:
    """Lower bound of ``min_phi sdf(c(phi))`` over circles ``c = o + R (cos x + sin y)``.

    Branch and bound on arcs: every arc's bound ``(f_a + f_b - ell) / 2`` is at most
    the minimum on it (``sdf`` is 1-Lipschitz, the circle moves ``R`` per radian);
    arcs whose bound is below the best sampled value are subdivided, the others are
    leaves, and the result is the smallest leaf bound.

    Parameters
    ----------
    sdf : callable
        ``(points (M, S, 3), lanes (M,) int) -> (M, S)`` signed distance of the solid
        at pose ``lanes[m]``, 1-Lipschitz in the point.
    centres_mm : (N, 3) float
        Circle centres.
    axis_x, axis_y : (N, 3) float
        Orthonormal in-plane axes of each circle.
    radius_mm : float
    exact_below_mm : float
        Circles whose whole-circle bound is at least this are not refined.

    Returns
    -------
    (N,) float
        Never above the true minimum; within :func:`circle_bound_slack_mm` of it.
    """
    n = centres_mm.shape[0]

    def points(lanes: np.ndarray, phi: FloatArray) -> FloatArray:  # phi (M, S)
        return np.asarray(
            centres_mm[lanes, None, :]
            + radius_mm
            * (
                np.cos(phi)[..., None] * axis_x[lanes, None, :]
                + np.sin(phi)[..., None] * axis_y[lanes, None, :]
            ),
            dtype=float,
        )

    m0 = CIRCLE_SAMPLES[0]
    width = 2.0 * np.pi / m0
    all_lanes = np.arange(n)
    phi = np.broadcast_to(np.arange(m0 + 1) * width, (n, m0 + 1))
    f = sdf(points(all_lanes, phi), all_lanes)
    bound = 0.5 * (f[:, :-1] + f[:, 1:] - radius_mm * width)  # (N, m0)
    result = bound.min(axis=1)
    lanes = np.flatnonzero(result < exact_below_mm)
    if lanes.size == 0:
        return np.asarray(result, dtype=float)
    best = f.min(axis=1)  # a sampled value: the true minimum is at most this
    leaf = np.full(n, np.inf)  # smallest bound of the arcs no longer refined
    row_lane = np.repeat(lanes, m0)
    row_start = np.tile(np.arange(m0) * width, lanes.size)
    row_bound = bound[lanes].reshape(-1)
    for sub in CIRCLE_SAMPLES[1:]:
        # refine only arcs that may hold a value below the best sample, at most
        # CIRCLE_MAX_ARCS per circle (lowest bounds first); the others are leaves
        order = np.lexsort((row_bound, row_lane))
        row_lane, row_start, row_bound = row_lane[order], row_start[order], row_bound[order]
        rank = np.arange(row_lane.size) - np.searchsorted(row_lane, row_lane, side="left")
        go = (row_bound < best[row_lane]) & (rank < CIRCLE_MAX_ARCS)
        np.minimum.at(leaf, row_lane[~go], row_bound[~go])
        row_lane, row_start, row_bound = row_lane[go], row_start[go], row_bound[go]
        if row_lane.size == 0:
            break
        width = width / sub
        grid = row_start[:, None] + np.arange(sub + 1)[None, :] * width  # (rows, sub + 1)
        fg = sdf(points(row_lane, grid), row_lane)
        np.minimum.at(best, row_lane, fg.min(axis=1))
        row_bound = (0.5 * (fg[:, :-1] + fg[:, 1:] - radius_mm * width)).reshape(-1)
        row_start = (row_start[:, None] + np.arange(sub)[None, :] * width).reshape(-1)
        row_lane = np.repeat(row_lane, sub)
    np.minimum.at(leaf, row_lane, row_bound)
    result[lanes] = leaf[lanes]
    return np.asarray(result, dtype=float)
