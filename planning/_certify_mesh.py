"""The certificate's own mesh clearances (independent of planning/mesh.py and collision.py).

A mesh body (fragment in the platform frame, bone in the base frame) is replaced
by its convex hull, computed here from the raw vertices with scipy's Qhull (not
the planner's trimesh hull). The hull contains the mesh, so every figure is never
above the mesh's true clearance; for a convex mesh it is the true one.

Distances are GJK on exact support functions (hull: the farthest hull vertex;
capped cylinder; segment; point), using the certificate's own simplex routine
(:func:`planning._certify_geometry._closest_on_tetrahedron`), reported by the best
*dual* value -- a lower bound of the signed distance for every iterate -- and
iterated until primal and dual differ by at most ``MESH_GJK_TOL_MM`` (1e-4 mm):
exact within that when apart. Touching or overlapping pairs report the larger of
the dual and the best separation ``min_B u.x - max_A u.x`` over the hull's face
normals, both bodies' frame axes and 64 fixed directions: for convex bodies the
signed distance is the maximum of that over all unit ``u``, so the figure is
minus at least the true penetration depth (exact for a point inside the hull:
the face normals give the exact depth).
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray
from scipy.spatial import ConvexHull

from planning._certify_geometry import (
    _closest_on_tetrahedron,
    _fibonacci_sphere,
    cylinder_support_mm,
    point_segment_distance_mm,
)
from planning.units import FloatArray

MESH_GJK_TOL_MM = 1e-4
"""GJK stops when primal and dual differ by at most this (mm)."""
MESH_GJK_MAX_ITER = 100

Support = Callable[[NDArray[np.intp], FloatArray], FloatArray]

_DIRS = _fibonacci_sphere(64)


@dataclass(frozen=True)
class CertHull:
    """A mesh's convex hull as the certificate uses it (its own Qhull)."""

    vertices_mm: FloatArray  # (H, 3) hull vertices, body frame
    normals: FloatArray  # (P, 3) outward unit face normals
    centre_mm: FloatArray  # (3,) mean of the hull vertices
    radius_mm: float  # largest distance of a hull vertex from centre_mm

    @staticmethod
    def of(vertices_mm: FloatArray) -> CertHull:
        v = np.asarray(vertices_mm, dtype=float)
        hull = ConvexHull(v)
        hv = v[hull.vertices]
        centre = hv.mean(axis=0)
        normals = np.asarray(hull.equations[:, :3], dtype=float)
        normals = np.unique(np.round(normals, 12), axis=0)
        radius = float(np.max(np.linalg.norm(hv - centre, axis=1)))
        return CertHull(hv, normals, centre, radius * (1.0 + 1e-12) + 1e-9)


def _dot(a: FloatArray, b: FloatArray) -> FloatArray:
    return np.asarray(np.sum(a * b, axis=-1), dtype=float)


def hull_support(h: CertHull, p: FloatArray, r: FloatArray) -> Support:
    def support(lanes: NDArray[np.intp], d: FloatArray) -> FloatArray:
        rl = r[lanes]
        local = np.einsum("nji,nj->ni", rl, d)
        k = np.argmax(local @ h.vertices_mm.T, axis=1)
        return np.asarray(p[lanes] + np.einsum("nij,nj->ni", rl, h.vertices_mm[k]), dtype=float)

    return support


def segment_support(a: FloatArray, b: FloatArray) -> Support:
    def support(lanes: NDArray[np.intp], d: FloatArray) -> FloatArray:
        al, bl = a[lanes], b[lanes]
        return np.asarray(np.where((_dot(d, bl) > _dot(d, al))[:, None], bl, al), dtype=float)

    return support


def cyl_support(e0: FloatArray, e1: FloatArray, radius_mm: float) -> Support:
    def support(lanes: NDArray[np.intp], d: FloatArray) -> FloatArray:
        rad = np.full(lanes.size, float(radius_mm))
        return cylinder_support_mm(e0[lanes], e1[lanes], rad, d)

    return support


def gjk_support_clearance_mm(
    sa: Support,
    sb: Support,
    x0: FloatArray,
    depth_dirs: Callable[[NDArray[np.intp]], FloatArray],
) -> FloatArray:
    """Signed clearance of convex bodies ``A``, ``B`` given by support maps, never above it.

    ``x0`` (M, 3) a point of ``A - B`` per lane; ``depth_dirs(lanes) -> (L, D, 3)``
    directions tried (with 64 fixed ones) for touching or overlapping lanes.
    """
    m = x0.shape[0]
    x = np.array(x0, dtype=float)
    simplex = np.repeat(x[:, None, :], 3, axis=1)
    lower = np.full(m, -np.inf)
    contact = np.zeros(m, dtype=bool)
    active = np.arange(m)
    for _ in range(MESH_GJK_MAX_ITER):
        if active.size == 0:
            break
        xa = x[active]
        xn = np.linalg.norm(xa, axis=1)
        touch = xn <= 1e-12
        s = sa(active, -xa) - sb(active, xa)
        dual = _dot(xa, s) / np.where(touch, 1.0, xn)
        lower[active] = np.where(touch, lower[active], np.maximum(lower[active], dual))
        done = touch | (xn - lower[active] <= MESH_GJK_TOL_MM)
        contact[active[touch]] = True
        tet = np.concatenate([simplex[active], s[:, None, :]], axis=1)
        x_new, simp_new, inside = _closest_on_tetrahedron(tet)
        stalled = _dot(x_new, x_new) >= xn**2 * (1.0 - 1e-14)
        contact[active[inside & ~done]] = True
        keep = ~(done | inside | stalled)
        idx = active[keep]
        x[idx] = x_new[keep]
        simplex[idx] = simp_new[keep]
        active = idx
    hit = np.flatnonzero(contact)
    if hit.size:
        d = np.concatenate(
            [depth_dirs(hit), np.broadcast_to(_DIRS, (hit.size, *_DIRS.shape))], axis=1
        )
        d = d / np.linalg.norm(d, axis=2, keepdims=True)
        nd = d.shape[1]
        lanes = np.repeat(hit, nd)
        flat = d.reshape(-1, 3)
        sep = (_dot(sb(lanes, -flat), flat) - _dot(sa(lanes, flat), flat)).reshape(hit.size, nd)
        lower[hit] = np.maximum(np.minimum(lower[hit], 0.0), np.minimum(sep.max(axis=1), 0.0))
    return np.asarray(lower, dtype=float)


def _identity(n: int) -> tuple[FloatArray, FloatArray]:
    return np.zeros((n, 3)), np.broadcast_to(np.eye(3), (n, 3, 3))


def _dirs(h: CertHull, r: FloatArray) -> Callable[[NDArray[np.intp]], FloatArray]:
    local = np.concatenate([np.eye(3), -np.eye(3), h.normals], axis=0)

    def dirs(lanes: NDArray[np.intp]) -> FloatArray:
        return np.asarray(np.einsum("nij,dj->ndi", r[lanes], local), dtype=float)

    return dirs


def hull_segment_clearance_mm(
    h: CertHull,
    a: FloatArray,
    b: FloatArray,
    p: FloatArray | None = None,
    r: FloatArray | None = None,
    exact_below_mm: float = np.inf,
) -> FloatArray:
    """Segments ``a -> b`` (M, 3) (points when equal) against the hull at poses ``(p, r)``."""
    a = np.asarray(a, dtype=float).reshape(-1, 3)
    b = np.asarray(b, dtype=float).reshape(-1, 3)
    n = a.shape[0]
    if p is None or r is None:
        p, r = _identity(n)
    c = p + r @ h.centre_mm
    cheap = point_segment_distance_mm(c, a, b) - h.radius_mm
    out = np.asarray(cheap, dtype=float).copy()
    near = np.flatnonzero(cheap < exact_below_mm)
    if near.size:
        pn, rn = p[near], r[near]
        out[near] = gjk_support_clearance_mm(
            segment_support(a[near], b[near]),
            hull_support(h, pn, rn),
            0.5 * (a[near] + b[near]) - c[near],
            _dirs(h, rn),
        )
    return out


def hull_cylinder_clearance_mm(
    h: CertHull,
    e0: FloatArray,
    e1: FloatArray,
    radius_mm: float,
    p: FloatArray | None = None,
    r: FloatArray | None = None,
    exact_below_mm: float = np.inf,
) -> FloatArray:
    """Capped cylinders (end-disc centres (M, 3)) against the hull at poses ``(p, r)``."""
    e0 = np.asarray(e0, dtype=float).reshape(-1, 3)
    e1 = np.asarray(e1, dtype=float).reshape(-1, 3)
    n = max(e0.shape[0], 0 if p is None else p.shape[0])
    e0 = np.ascontiguousarray(np.broadcast_to(e0, (n, 3)))
    e1 = np.ascontiguousarray(np.broadcast_to(e1, (n, 3)))
    if p is None or r is None:
        p, r = _identity(n)
    c = p + r @ h.centre_mm
    cheap = point_segment_distance_mm(c, e0, e1) - h.radius_mm - radius_mm
    out = np.asarray(cheap, dtype=float).copy()
    near = np.flatnonzero(cheap < exact_below_mm)
    if near.size:
        pn, rn = p[near], r[near]
        hd = _dirs(h, rn)
        axis = e1[near] - e0[near]

        def dirs(lanes: NDArray[np.intp]) -> FloatArray:
            ax = axis[lanes, None, :]
            return np.concatenate([hd(lanes), ax, -ax], axis=1)

        out[near] = gjk_support_clearance_mm(
            cyl_support(e0[near], e1[near], radius_mm),
            hull_support(h, pn, rn),
            0.5 * (e0[near] + e1[near]) - c[near],
            dirs,
        )
    return out


def hull_hull_clearance_mm(
    ha: CertHull,
    pa: FloatArray,
    ra: FloatArray,
    hb: CertHull,
    pb: FloatArray | None = None,
    rb: FloatArray | None = None,
    exact_below_mm: float = np.inf,
) -> FloatArray:
    """Two hulls at per-lane poses (``hb`` fixed at identity when ``pb`` is None)."""
    n = pa.shape[0]
    if pb is None or rb is None:
        pb, rb = _identity(n)
    ca = pa + ra @ ha.centre_mm
    cb = pb + rb @ hb.centre_mm
    cheap = np.linalg.norm(ca - cb, axis=1) - ha.radius_mm - hb.radius_mm
    out = np.asarray(cheap, dtype=float).copy()
    near = np.flatnonzero(cheap < exact_below_mm)
    if near.size:
        da, db = _dirs(ha, ra[near]), _dirs(hb, rb[near])

        def dirs(lanes: NDArray[np.intp]) -> FloatArray:
            return np.concatenate([da(lanes), db(lanes)], axis=1)

        out[near] = gjk_support_clearance_mm(
            hull_support(ha, pa[near], ra[near]),
            hull_support(hb, pb[near], rb[near]),
            ca[near] - cb[near],
            dirs,
        )
    return out
