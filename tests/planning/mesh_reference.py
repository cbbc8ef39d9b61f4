"""Brute-force references for the mesh tests (exact, slow, independent of planning/)."""

from __future__ import annotations

import numpy as np


def point_triangle_distance(points: np.ndarray, tri: np.ndarray) -> np.ndarray:
    """Exact distances ``(N, F)`` from points ``(N, 3)`` to triangles ``(F, 3, 3)``.

    Ericson, Real-Time Collision Detection 5.1.5 (closest point on a triangle), vectorised.
    """
    p = points[:, None, :]
    a, b, c = tri[None, :, 0], tri[None, :, 1], tri[None, :, 2]
    ab, ac, ap = b - a, c - a, p - a
    d1, d2 = (ab * ap).sum(-1), (ac * ap).sum(-1)
    bp = p - b
    d3, d4 = (ab * bp).sum(-1), (ac * bp).sum(-1)
    cp = p - c
    d5, d6 = (ab * cp).sum(-1), (ac * cp).sum(-1)
    vc = d1 * d4 - d3 * d2
    vb = d5 * d2 - d1 * d6
    va = d3 * d6 - d5 * d4
    denom = va + vb + vc
    with np.errstate(divide="ignore", invalid="ignore"):
        v = vb / denom
        w = vc / denom
        res = a + ab * v[..., None] + ac * w[..., None]
        # edges
        t_ab = d1 / (d1 - d3)
        e_ab = a + ab * t_ab[..., None]
        t_ac = d2 / (d2 - d6)
        e_ac = a + ac * t_ac[..., None]
        t_bc = (d4 - d3) / ((d4 - d3) + (d5 - d6))
        e_bc = b + (c - b) * t_bc[..., None]
    res = np.where(((va <= 0) & (d4 - d3 >= 0) & (d5 - d6 >= 0))[..., None], e_bc, res)
    res = np.where(((vb <= 0) & (d2 >= 0) & (d6 <= 0))[..., None], e_ac, res)
    res = np.where(((vc <= 0) & (d1 >= 0) & (d3 <= 0))[..., None], e_ab, res)
    res = np.where(((d6 >= 0) & (d5 <= d6))[..., None], np.broadcast_to(c, res.shape), res)
    res = np.where(((d3 >= 0) & (d4 <= d3))[..., None], np.broadcast_to(b, res.shape), res)
    res = np.where(((d1 <= 0) & (d2 <= 0))[..., None], np.broadcast_to(a, res.shape), res)
    return np.linalg.norm(p - res, axis=-1)


def winding_number(points: np.ndarray, tri: np.ndarray) -> np.ndarray:
    """Generalised winding number ``(N,)`` of a closed outward mesh (1 inside, 0 outside)."""
    a = tri[None, :, 0] - points[:, None]
    b = tri[None, :, 1] - points[:, None]
    c = tri[None, :, 2] - points[:, None]
    la, lb, lc = (np.linalg.norm(x, axis=-1) for x in (a, b, c))
    num = (a * np.cross(b, c)).sum(-1)
    den = la * lb * lc + (a * b).sum(-1) * lc + (a * c).sum(-1) * lb + (b * c).sum(-1) * la
    return 2.0 * np.arctan2(num, den).sum(axis=1) / (4.0 * np.pi)


def signed_distance(points: np.ndarray, vertices: np.ndarray, faces: np.ndarray) -> np.ndarray:
    """Exact signed distance ``(N,)`` of points from a closed mesh (negative inside)."""
    tri = vertices[faces]
    d = point_triangle_distance(points, tri).min(axis=1)
    inside = winding_number(points, tri) > 0.5
    return np.where(inside, -d, d)


def segment_segment_distance(p0, p1, q0, q1) -> np.ndarray:  # type: ignore[no-untyped-def]
    """Exact distances between segment batches (Ericson 5.1.9), broadcasting ``(..., 3)``."""
    d1, d2, r = p1 - p0, q1 - q0, p0 - q0
    a, e = (d1 * d1).sum(-1), (d2 * d2).sum(-1)
    f, c, b = (d2 * r).sum(-1), (d1 * r).sum(-1), (d1 * d2).sum(-1)
    denom = a * e - b * b
    with np.errstate(divide="ignore", invalid="ignore"):
        s = np.where(denom > 1e-12, np.clip((b * f - c * e) / denom, 0, 1), 0.0)
        t = (b * s + f) / e
        s = np.where(t < 0, np.clip(-c / a, 0, 1), np.where(t > 1, np.clip((b - c) / a, 0, 1), s))
    t = np.clip(t, 0, 1)
    return np.linalg.norm(p0 + s[..., None] * d1 - q0 - t[..., None] * d2, axis=-1)


def polytope_distance(va: np.ndarray, fa: np.ndarray, vb: np.ndarray, fb: np.ndarray) -> float:
    """Exact distance of two disjoint closed triangle meshes' surfaces (brute force):
    vertex-triangle both ways and edge-edge."""
    ta, tb = va[fa], vb[fb]
    d = min(point_triangle_distance(va, tb).min(), point_triangle_distance(vb, ta).min())
    ea = np.concatenate([fa[:, [0, 1]], fa[:, [1, 2]], fa[:, [2, 0]]])
    eb = np.concatenate([fb[:, [0, 1]], fb[:, [1, 2]], fb[:, [2, 0]]])
    p0, p1 = va[ea[:, 0]][:, None], va[ea[:, 1]][:, None]
    q0, q1 = vb[eb[:, 0]][None], vb[eb[:, 1]][None]
    return float(min(d, segment_segment_distance(p0, p1, q0, q1).min()))
