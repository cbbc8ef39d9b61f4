"""Triangle meshes (STL / PLY / OBJ) as solid fragments and bones: loading, checks, clearances.

Units and frames
----------------
Mesh coordinates are millimetres. A **fragment** mesh is given in the platform
frame (the fragment reference point, the fracture end, at the origin; it moves
with the platform), a **bone** mesh in the base frame (fixed).

Loading (:func:`load_mesh`)
---------------------------
The bytes are read by trimesh with a declared format (``stl`` binary or ASCII,
``ply``, ``obj``) and refused with a :class:`MeshError` that names the field, the
value and the limit when: larger than :data:`MAX_MESH_BYTES`, unreadable, more
than :data:`MAX_MESH_TRIANGLES` triangles, non-finite coordinates, degenerate
(zero-area) triangles, not watertight (every edge shared by exactly two
triangles, consistent winding), or enclosing no volume (``<= MIN_VOLUME_MM3``).

Collision model of the planner (conservative)
---------------------------------------------
Every clearance of a mesh is computed against its **convex hull**. The hull
contains the mesh, so the hull's clearance is never above the mesh's: a mesh is
never reported clearer than it is (for a convex mesh, e.g. a tessellated
cylinder, the two agree). The distance of two convex bodies (hull, capped
cylinder, segment, point) is found by GJK on their support functions; its
*dual* value ``min_{k in A - B} u . k`` (``u`` the unit GJK direction) is a lower
bound of the signed distance for any iterate and is what is returned, within
``GJK_TOL_MM`` (1e-4 mm) or ``GJK_REL_TOL`` (2 %) of the clearance, whichever is
larger, when the bodies are apart (tight near contact, looser far away, where it
only feeds the motion checks' rate bounds). Small batches (the planner's single
states) take a plain-float simplex step, large ones a vectorised one (same rules).
When they touch or overlap the figure is minus a penetration depth estimate: the largest separation
``-(h_A(u) + h_B(-u))`` over the GJK direction, the frame axes of both bodies and
96 fixed directions -- for convex bodies the signed distance is the maximum of
that over all unit ``u``, so the estimate is at least the true depth (never
understates a penetration). Pairs whose bounding-capsule bound is at least
``refine_below_mm`` keep that (lower) bound.
"""

from __future__ import annotations

import io
from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np
from numpy.typing import ArrayLike, NDArray

from planning.collision import (
    _cross3,
    _dot,
    segment_point_distance_mm,
    segment_segment_distance_mm,
)
from planning.errors import InvalidInputError
from planning.units import FloatArray

MAX_MESH_BYTES = 10_000_000
"""Largest mesh file accepted (bytes)."""
MAX_MESH_TRIANGLES = 100_000
"""Most triangles accepted in one mesh."""
MAX_MESH_COORD_MM = 1.0e4
"""Largest ``|coordinate|`` of a mesh vertex, mm (a case's coordinates have the same bound)."""
MIN_VOLUME_MM3 = 1e-3
"""A mesh must enclose more than this volume (mm^3)."""
MESH_FORMATS = ("stl", "ply", "obj")
"""Declared file formats trimesh reads for us (STL binary and ASCII, PLY, OBJ)."""
POSE_FLAG_DISTANCE_MM = 100.0
"""A mesh whose centroid lies farther than this from its declared pose is flagged."""
MAX_DEPTH_NORMALS = 200
"""Hull face normals (largest faces first) tried as directions for a penetration depth."""
GJK_TOL_MM = 1e-4
"""GJK stops when its primal and dual values differ by less (mm)."""
GJK_REL_TOL = 0.02
"""...or by less than this fraction of the clearance (0.2 mm at 10 mm; still a lower bound)."""
GJK_MAX_ITER = 64
"""Iteration cap; an open lane keeps its best dual value (still a lower bound)."""


class MeshError(InvalidInputError):
    """A mesh that cannot be used, with the field, value and limit that say why."""

    def __init__(self, field: str, message: str, value: object = None, limit: object = None):
        super().__init__(message)
        self.field = field
        self.message = message
        self.value = value
        self.limit = limit

    def as_dict(self) -> dict[str, object]:
        return {
            "field": self.field,
            "message": self.message,
            "value": self.value,
            "limit": self.limit,
        }


def _frozen(a: ArrayLike, dtype: type = float) -> NDArray[np.generic]:
    out: NDArray[np.generic] = np.array(a, dtype=dtype)
    out.setflags(write=False)
    return out


@dataclass(frozen=True)
class TriangleMesh:
    """A closed triangle mesh and the data its collision model needs.

    Attributes
    ----------
    vertices_mm : (V, 3) float
        Vertex coordinates, mm, in the body's frame (platform frame for a fragment,
        base frame for a bone).
    faces : (F, 3) int
        Vertex indices of each triangle (outward winding).
    name : str
    hull_vertices_mm : (H, 3) float
        Vertices of the convex hull (derived): the planner's collision model.
    volume_mm3 : float
        Enclosed volume (derived).
    centroid_mm : (3,) float
        Centre of volume (derived).
    """

    vertices_mm: FloatArray
    faces: NDArray[np.int64]
    name: str = ""
    hull_vertices_mm: FloatArray = field(init=False, repr=False)
    volume_mm3: float = field(init=False)
    centroid_mm: FloatArray = field(init=False, repr=False)
    axis_mm: tuple[FloatArray, FloatArray] = field(init=False, repr=False)
    capsule_radius_mm: float = field(init=False)
    hull_normals: FloatArray = field(init=False, repr=False)

    def __post_init__(self) -> None:
        import trimesh

        v = np.asarray(self.vertices_mm, dtype=float)
        f = np.asarray(self.faces)
        if v.ndim != 2 or v.shape[1] != 3 or v.shape[0] < 4:
            raise MeshError("vertices", f"a mesh needs (V >= 4, 3) vertices, got {v.shape}")
        if not np.all(np.isfinite(v)):
            raise MeshError("vertices", "mesh vertices must be finite (NaN or infinity found)")
        if f.ndim != 2 or f.shape[1] != 3 or f.shape[0] < 4 or f.min() < 0 or f.max() >= len(v):
            raise MeshError(
                "faces", f"a mesh needs (F >= 4, 3) valid vertex indices, got {f.shape}"
            )
        tm = trimesh.Trimesh(vertices=v, faces=f, process=False)
        volume = float(tm.volume)
        hull = tm.convex_hull
        hv = np.asarray(hull.vertices, dtype=float)
        centre = hv.mean(axis=0)
        # bounding capsule: principal axis of the hull vertices, radius = largest
        # distance from it; it contains every vertex, hence the hull (convex)
        _, _, vt = np.linalg.svd(hv - centre, full_matrices=False)
        u = vt[0]
        t = (hv - centre) @ u
        a = centre + t.min() * u
        b = centre + t.max() * u
        radius = float(np.max(segment_point_distance_mm(a, b, hv)))
        object.__setattr__(self, "vertices_mm", _frozen(v))
        object.__setattr__(self, "faces", _frozen(f, np.int64))
        object.__setattr__(self, "hull_vertices_mm", _frozen(hv))
        object.__setattr__(self, "volume_mm3", volume)
        object.__setattr__(self, "centroid_mm", _frozen(np.asarray(tm.center_mass, dtype=float)))
        object.__setattr__(self, "axis_mm", (_frozen(a), _frozen(b)))
        object.__setattr__(self, "capsule_radius_mm", radius * (1.0 + 1e-12) + 1e-9)
        # the hull's largest faces' normals: candidate directions for penetration depth
        order = np.argsort(-np.asarray(hull.area_faces))[:MAX_DEPTH_NORMALS]
        object.__setattr__(self, "hull_normals", _frozen(np.asarray(hull.face_normals)[order]))

    @property
    def triangles(self) -> int:
        return int(self.faces.shape[0])

    @property
    def bounds_mm(self) -> FloatArray:
        """``(2, 3)`` lowest and highest corner of the axis-aligned bounding box."""
        return np.stack([self.vertices_mm.min(axis=0), self.vertices_mm.max(axis=0)])

    @property
    def reach_mm(self) -> float:
        """Largest distance of a vertex from the frame origin (mm): how far a mesh
        point can be from the platform origin, for the motion rate bounds."""
        return float(np.max(np.linalg.norm(self.vertices_mm, axis=1)))

    def transformed(self, rotation: ArrayLike, translation_mm: ArrayLike) -> TriangleMesh:
        """The mesh with vertices ``R v + t`` (e.g. a fragment mesh placed at a pose)."""
        r = np.asarray(rotation, dtype=float).reshape(3, 3)
        t = np.asarray(translation_mm, dtype=float).reshape(3)
        return TriangleMesh(self.vertices_mm @ r.T + t, self.faces, self.name)


# ----------------------------------------------------------------------------- loading


def load_mesh(
    data: bytes, file_type: str, name: str = "", field_name: str = "file"
) -> TriangleMesh:
    """Read and check a mesh file (see the module docstring for every refusal).

    Parameters
    ----------
    data : bytes
        The file's bytes (coordinates in mm).
    file_type : str
        ``"stl"``, ``"ply"`` or ``"obj"`` (declared, not guessed from the content).
    field_name : str
        Field named in the errors (e.g. ``"file"`` or ``"fragment.mesh_file"``).

    Raises
    ------
    MeshError
    """
    import trimesh

    kind = file_type.lower().lstrip(".")
    if kind not in MESH_FORMATS:
        raise MeshError(
            field_name,
            f"unsupported mesh format {file_type!r}: give one of {', '.join(MESH_FORMATS)}",
            file_type,
            list(MESH_FORMATS),
        )
    if len(data) > MAX_MESH_BYTES:
        raise MeshError(
            field_name,
            f"the mesh file has {len(data)} bytes, more than the {MAX_MESH_BYTES} allowed",
            len(data),
            MAX_MESH_BYTES,
        )
    if not data:
        raise MeshError(field_name, "the mesh file is empty", 0, "at least 1 triangle")
    try:
        tm = trimesh.load(io.BytesIO(data), file_type=kind, force="mesh", process=False)
    except Exception as err:  # trimesh raises many kinds; all mean unreadable
        raise MeshError(
            field_name, f"the {kind.upper()} file cannot be read: {err}", kind, None
        ) from None
    if not isinstance(tm, trimesh.Trimesh) or len(tm.faces) == 0:
        raise MeshError(field_name, f"the {kind.upper()} file holds no triangles", 0, ">= 4")
    n_tri = len(tm.faces)
    if n_tri > MAX_MESH_TRIANGLES:
        raise MeshError(
            field_name,
            f"the mesh has {n_tri} triangles, more than the {MAX_MESH_TRIANGLES} allowed",
            n_tri,
            MAX_MESH_TRIANGLES,
        )
    v = np.asarray(tm.vertices, dtype=float)
    if not np.all(np.isfinite(v)):
        bad = int(np.count_nonzero(~np.isfinite(v).all(axis=1)))
        raise MeshError(field_name, f"{bad} mesh vertices are NaN or infinite", bad, 0)
    far = float(np.max(np.abs(v), initial=0.0))
    if far > MAX_MESH_COORD_MM:
        # 1e308 passed as finite and overflowed in the geometry ("degenerate geometry")
        raise MeshError(
            field_name,
            f"a mesh vertex coordinate is {far:.6g} mm, beyond the {MAX_MESH_COORD_MM:g} mm "
            "allowed (coordinates are mm in the base frame)",
            far,
            MAX_MESH_COORD_MM,
        )
    tm.merge_vertices()
    tri = np.asarray(tm.triangles, dtype=float)
    area = 0.5 * np.linalg.norm(np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0]), axis=1)
    scale = float(np.max(np.ptp(v, axis=0))) if len(v) else 0.0
    degenerate = int(np.count_nonzero(area <= 1e-12 * max(scale, 1e-300) ** 2))
    if degenerate:
        raise MeshError(
            field_name,
            f"the mesh has {degenerate} degenerate (zero-area) triangles",
            degenerate,
            0,
        )
    if not tm.is_watertight or not tm.is_winding_consistent:
        edges = np.sort(np.asarray(tm.edges), axis=1)
        _, counts = np.unique(edges, axis=0, return_counts=True)
        open_edges = int(np.count_nonzero(counts != 2))
        raise MeshError(
            field_name,
            "the mesh is not watertight (a closed surface with consistent winding is needed "
            f"to enclose a solid): {open_edges} edges are not shared by exactly two triangles",
            open_edges,
            0,
        )
    volume = float(tm.volume)
    if volume < 0.0:  # inward winding: flip it, the solid is the same
        tm.invert()
        volume = -volume
    if not volume > MIN_VOLUME_MM3:
        raise MeshError(
            field_name,
            f"the mesh encloses {volume:.3g} mm^3, not more than {MIN_VOLUME_MM3:g} mm^3 "
            "(flat or empty; units are mm)",
            volume,
            MIN_VOLUME_MM3,
        )
    return TriangleMesh(np.asarray(tm.vertices, dtype=float), np.asarray(tm.faces), name)


def pose_flag(mesh: TriangleMesh, declared_mm: ArrayLike, what: str) -> str | None:
    """A warning when the mesh's centroid lies > :data:`POSE_FLAG_DISTANCE_MM` from its
    declared position (same frame), else ``None``."""
    d = float(np.linalg.norm(mesh.centroid_mm - np.asarray(declared_mm, dtype=float)))
    if d <= POSE_FLAG_DISTANCE_MM:
        return None
    return (
        f"the {what} mesh's centroid lies {d:.1f} mm from its declared position "
        f"{np.round(np.asarray(declared_mm, dtype=float), 3).tolist()} mm, more than "
        f"{POSE_FLAG_DISTANCE_MM:g} mm: check the mesh's frame and units (mm)"
    )


# ------------------------------------------------------------------------ GJK (planner)

Support = Callable[[NDArray[np.intp], FloatArray], FloatArray]
"""``support(lanes (M,), directions (M, 3)) -> (M, 3)``: argmax of ``d . x`` over a body."""


def _d3(a: FloatArray, b: FloatArray) -> FloatArray:
    """Dot product over the last axis of length 3 (cheaper than einsum for small arrays)."""
    return np.asarray(a[..., 0] * b[..., 0] + a[..., 1] * b[..., 1] + a[..., 2] * b[..., 2])


_F_B, _F_C = np.array([0, 0, 1]), np.array([1, 2, 2])


def _min_norm_step(
    face: FloatArray, w: FloatArray
) -> tuple[FloatArray, FloatArray, NDArray[np.bool_]]:
    """GJK's simplex step: the closest point to the origin of ``conv(face + {w})``.

    ``face`` (M, 3, 3) is the previous simplex (repeated vertices allowed) and ``w``
    (M, 3) the new support point. The closest point lies in the relative interior of
    a face holding ``w`` (else GJK makes no progress and the caller stops): it is
    the projection of the origin onto that face's affine hull with positive
    barycentric weights, and of all such projections (each a point of the hull) it
    has the least norm. Candidates: ``w``, the 3 edges and 3 triangles with ``w``,
    and the tetrahedron (origin inside).

    Returns
    -------
    x : (M, 3) float
    simplex : (M, 3, 3) float
        The face holding ``x`` (vertices repeated to 3 slots).
    inside : (M,) bool
        The origin lies inside the (non-degenerate) tetrahedron.
    """
    m = w.shape[0]
    wb = w[:, None, :]
    # edges w -> face[i]
    e = face - wb
    ee = _d3(e, e)
    t = -_d3(wb, e) / np.where(ee > 1e-24, ee, 1.0)
    ok_e = (ee > 1e-24) & (t > 0.0) & (t < 1.0)
    xe = wb + t[..., None] * e
    de = np.where(ok_e, _d3(xe, xe), np.inf)
    # triangles (w, face[b], face[c])
    e1, e2 = face[:, _F_B] - wb, face[:, _F_C] - wb
    g11, g12, g22 = _d3(e1, e1), _d3(e1, e2), _d3(e2, e2)
    r1, r2 = -_d3(e1, wb), -_d3(e2, wb)
    det = g11 * g22 - g12 * g12
    good = det > 1e-14 * np.maximum(g11 * g22, 1e-300)
    dsafe = np.where(good, det, 1.0)
    u = (g22 * r1 - g12 * r2) / dsafe
    v = (g11 * r2 - g12 * r1) / dsafe
    ok_t = good & (u > 0.0) & (v > 0.0) & (u + v < 1.0)
    xt = wb + u[..., None] * e1 + v[..., None] * e2
    dt = np.where(ok_t, _d3(xt, xt), np.inf)
    # tetrahedron: the origin is inside when it is on the inner side of all 4 faces
    a, b, c = face[:, 0], face[:, 1], face[:, 2]
    # side of the origin and of the opposite vertex for each face: one batched product
    p0 = np.stack([a, w, w, w], axis=1)  # a point of each face
    p1 = np.stack([b, b, c, a], axis=1)
    p2 = np.stack([c, c, a, b], axis=1)
    opp = np.stack([w, a, b, c], axis=1)
    nrm = _cross3(p1 - p0, p2 - p0)
    side_v = _d3(nrm, opp - p0)
    side_o = -_d3(nrm, p0)
    scale = np.max(ee, axis=1) ** 1.5
    nondeg = np.abs(side_v[:, 0]) > 1e-12 * np.maximum(scale, 1e-300)
    inside = nondeg & np.all(side_v * side_o > 0.0, axis=1)

    dw = _d3(w, w)[:, None]
    ds = np.concatenate([dw, de, dt], axis=1)  # (M, 7)
    k = np.argmin(ds, axis=1)
    rows = np.arange(m)
    xs = np.concatenate([wb, xe, xt], axis=1)
    x = xs[rows, k]
    # the face that holds x (w is kept as slot 0)
    simplex = np.repeat(wb, 3, axis=1).copy()
    is_e = (k >= 1) & (k <= 3)
    ke = np.clip(k - 1, 0, 2)
    simplex[is_e, 1] = face[rows[is_e], ke[is_e]]
    simplex[is_e, 2] = simplex[is_e, 1]
    is_t = k >= 4
    kt = np.clip(k - 4, 0, 2)
    simplex[is_t, 1] = face[rows[is_t], _F_B[kt[is_t]]]
    simplex[is_t, 2] = face[rows[is_t], _F_C[kt[is_t]]]
    x = np.where(inside[:, None], 0.0, x)
    return np.asarray(x, dtype=float), np.asarray(simplex, dtype=float), inside


Vec = tuple[float, float, float]


def _sub(a: Vec, b: Vec) -> Vec:
    return (a[0] - b[0], a[1] - b[1], a[2] - b[2])


def _dotp(a: Vec, b: Vec) -> float:
    return a[0] * b[0] + a[1] * b[1] + a[2] * b[2]


def _crossp(a: Vec, b: Vec) -> Vec:
    return (a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0])


def _step_one(face: list[Vec], w: Vec) -> tuple[Vec, list[Vec], bool]:
    """:func:`_min_norm_step` for one lane in plain floats (small batches: no numpy overhead).

    Same candidates, same rules, same result.
    """
    best_d = _dotp(w, w)
    best_x, best_s = w, [w, w, w]
    for f in face:
        e = _sub(f, w)
        ee = _dotp(e, e)
        if ee > 1e-24:
            t = -_dotp(w, e) / ee
            if 0.0 < t < 1.0:
                x = (w[0] + t * e[0], w[1] + t * e[1], w[2] + t * e[2])
                d = _dotp(x, x)
                if d < best_d:
                    best_d, best_x, best_s = d, x, [w, f, f]
    for ib, ic in ((0, 1), (0, 2), (1, 2)):
        fb, fc = face[ib], face[ic]
        e1, e2 = _sub(fb, w), _sub(fc, w)
        g11, g12, g22 = _dotp(e1, e1), _dotp(e1, e2), _dotp(e2, e2)
        det = g11 * g22 - g12 * g12
        if not det > 1e-14 * max(g11 * g22, 1e-300):
            continue
        r1, r2 = -_dotp(e1, w), -_dotp(e2, w)
        u = (g22 * r1 - g12 * r2) / det
        v = (g11 * r2 - g12 * r1) / det
        if u > 0.0 and v > 0.0 and u + v < 1.0:
            x = (
                w[0] + u * e1[0] + v * e2[0],
                w[1] + u * e1[1] + v * e2[1],
                w[2] + u * e1[2] + v * e2[2],
            )
            d = _dotp(x, x)
            if d < best_d:
                best_d, best_x, best_s = d, x, [w, fb, fc]
    a, b, c = face
    scale = max(_dotp(_sub(f, w), _sub(f, w)) for f in face) ** 1.5
    inside = True
    for k, (p0, p1, p2, opp) in enumerate(((a, b, c, w), (w, b, c, a), (w, c, a, b), (w, a, b, c))):
        n = _crossp(_sub(p1, p0), _sub(p2, p0))
        side_v = _dotp(n, _sub(opp, p0))
        side_o = -_dotp(n, p0)
        if k == 0 and not abs(side_v) > 1e-12 * max(scale, 1e-300):
            inside = False
            break
        if not side_v * side_o > 0.0:
            inside = False
            break
    if inside:
        return (0.0, 0.0, 0.0), best_s, True
    return best_x, best_s, False


SCALAR_LANES = 12
"""GJK batches of at most this many lanes take the plain-float simplex step."""


def _fibonacci_directions(n: int) -> FloatArray:
    k = np.arange(n) + 0.5
    polar = np.arccos(1.0 - 2.0 * k / n)
    azimuth = np.pi * (1.0 + 5.0**0.5) * k
    return np.stack(
        [np.cos(azimuth) * np.sin(polar), np.sin(azimuth) * np.sin(polar), np.cos(polar)], axis=1
    )


_FIXED_DIRECTIONS = _fibonacci_directions(96)


def gjk_lower_bound_mm(
    support_a: Support,
    support_b: Support,
    x0: FloatArray,
    candidate_dirs: Callable[[NDArray[np.intp]], FloatArray] | None = None,
    tol_mm: float = GJK_TOL_MM,
    max_iter: int = GJK_MAX_ITER,
    rel_tol: float = GJK_REL_TOL,
) -> tuple[FloatArray, FloatArray]:
    """Lower and upper bounds of the signed distance of convex bodies ``A``, ``B``, per lane.

    Parameters
    ----------
    support_a, support_b : Support
        Support maps of the bodies (see :data:`Support`).
    x0 : (M, 3) float
        A point of ``A - B`` per lane (e.g. the difference of two interior points).
    candidate_dirs : callable, optional
        ``lanes (L,) -> (L, D, 3)``: extra directions tried for touching or
        overlapping lanes (the fixed 96 are always tried).

    Returns
    -------
    lower : (M,) float
        Never above the signed distance (see the module docstring).
    upper : (M,) float
        ``|x|`` of the last iterate: never below the (unsigned) distance; 0 in contact.
    """
    m = x0.shape[0]
    x = np.array(x0, dtype=float)
    # start on the boundary: the support point of A - B against the given direction
    ok0 = _d3(x, x) > 1e-24
    if np.any(ok0):
        lanes0 = np.flatnonzero(ok0)
        x[lanes0] = support_a(lanes0, -x[lanes0]) - support_b(lanes0, x[lanes0])
    simplex = np.repeat(x[:, None, :], 3, axis=1)
    lower = np.full(m, -np.inf)
    upper = np.sqrt(_d3(x, x))
    contact = np.zeros(m, dtype=bool)
    active = np.arange(m)
    for _ in range(max_iter):
        if active.size == 0:
            break
        xa = x[active]
        xn = np.sqrt(_d3(xa, xa))
        touch = xn <= 1e-12
        w = support_a(active, -xa) - support_b(active, xa)
        dual = _d3(xa, w) / np.where(touch, 1.0, xn)
        low = np.where(touch, lower[active], np.maximum(lower[active], dual))
        lower[active] = low
        upper[active] = xn
        # stop at the tolerance, or (a lower bound either way) within REL_TOL of a
        # clearance far above it
        done = touch | (xn - low <= tol_mm + rel_tol * np.maximum(low, 0.0))
        contact[active[touch]] = True
        if active.size <= SCALAR_LANES:
            x_new = np.empty_like(w)
            s_new = np.empty((active.size, 3, 3))
            inside = np.zeros(active.size, dtype=bool)
            faces = simplex[active].tolist()
            for i, wi in enumerate(w.tolist()):
                xi, si, ins = _step_one([tuple(f) for f in faces[i]], tuple(wi))
                x_new[i], s_new[i], inside[i] = xi, si, ins
        else:
            x_new, s_new, inside = _min_norm_step(simplex[active], w)
        stalled = _d3(x_new, x_new) >= xn**2 * (1.0 - 1e-12)
        contact[active[inside & ~done]] = True
        upper[active[inside & ~done]] = 0.0
        keep = ~(done | inside | stalled)
        idx = active[keep]
        x[idx] = x_new[keep]
        simplex[idx] = s_new[keep]
        active = idx
    hit = np.flatnonzero(contact)
    if hit.size:
        dirs = np.broadcast_to(_FIXED_DIRECTIONS, (hit.size, *_FIXED_DIRECTIONS.shape))
        if candidate_dirs is not None:
            dirs = np.concatenate([candidate_dirs(hit), dirs], axis=1)
        nrm = np.linalg.norm(dirs, axis=2, keepdims=True)
        dirs = dirs / np.where(nrm > 1e-12, nrm, 1.0)
        nd = dirs.shape[1]
        lanes = np.repeat(hit, nd)
        flat = dirs.reshape(-1, 3)
        # separation along u: min_B u.x - max_A u.x <= signed distance (A - B side)
        sep_flat = np.empty(lanes.size)
        for lo in range(0, lanes.size, 8192):  # bounded memory
            sl = slice(lo, lo + 8192)
            ha = _d3(support_a(lanes[sl], flat[sl]), flat[sl])
            hb = _d3(support_b(lanes[sl], -flat[sl]), flat[sl])
            sep_flat[sl] = hb - ha
        sep = sep_flat.reshape(hit.size, nd)
        # x = a - b: the separation with u pointing from A to B is min_B - max_A
        best = np.max(np.where(nrm[..., 0] > 1e-12, sep, -np.inf), axis=1)
        lower[hit] = np.maximum(np.minimum(lower[hit], 0.0), np.minimum(best, 0.0))
        upper[hit] = 0.0
    return lower, upper


# ------------------------------------------------------------------- support maps


def hull_support(mesh: TriangleMesh, positions_mm: FloatArray, rotations: FloatArray) -> Support:
    """Support map of the mesh's hull placed at per-lane poses ``x = p + R v``."""
    hv = mesh.hull_vertices_mm
    # the hull's vertices at every lane's pose, (M, H, 3): a support is then one product
    world = positions_mm[:, None, :] + hv[None, :, :] @ np.swapaxes(rotations, 1, 2)

    def support(lanes: NDArray[np.intp], d: FloatArray) -> FloatArray:
        if lanes.size <= 64:  # small batches: one product with the posed vertices
            wl = world[lanes]
            k = np.argmax((wl @ d[:, :, None])[:, :, 0], axis=1)
            return np.asarray(wl[np.arange(lanes.size), k], dtype=float)
        r = rotations[lanes]
        local = (np.swapaxes(r, 1, 2) @ d[:, :, None])[:, :, 0]  # R^T d
        k = np.argmax(local @ hv.T, axis=1)
        return np.asarray(positions_mm[lanes] + (r @ hv[k][:, :, None])[:, :, 0], dtype=float)

    return support


def segment_support(a_mm: FloatArray, b_mm: FloatArray) -> Support:
    """Support map of segments (a point when ``a == b``)."""

    def support(lanes: NDArray[np.intp], d: FloatArray) -> FloatArray:
        a, b = a_mm[lanes], b_mm[lanes]
        return np.asarray(np.where((_dot(d, b) > _dot(d, a))[:, None], b, a), dtype=float)

    return support


def cylinder_support(e0_mm: FloatArray, e1_mm: FloatArray, radius_mm: float) -> Support:
    """Support map of capped solid cylinders (end-disc centres ``e0``, ``e1``)."""
    axis_all = e1_mm - e0_mm
    u_all = axis_all / np.sqrt(_d3(axis_all, axis_all))[:, None]

    def support(lanes: NDArray[np.intp], d: FloatArray) -> FloatArray:
        u = u_all[lanes]
        end = np.where((_d3(d, axis_all[lanes]) > 0.0)[:, None], e1_mm[lanes], e0_mm[lanes])
        perp = d - _d3(d, u)[:, None] * u
        pn = np.sqrt(_d3(perp, perp))
        scale = radius_mm / np.where(pn > 1e-14, pn, np.inf)
        return np.asarray(end + scale[:, None] * perp, dtype=float)

    return support


def _poses(
    n: int, positions_mm: ArrayLike | None, rotations: ArrayLike | None
) -> tuple[FloatArray, FloatArray]:
    p = np.zeros((n, 3)) if positions_mm is None else np.asarray(positions_mm, dtype=float)
    r = np.broadcast_to(np.eye(3), (n, 3, 3)) if rotations is None else np.asarray(rotations)
    p = np.ascontiguousarray(np.broadcast_to(p.reshape(-1, 3), (n, 3)))
    r = np.ascontiguousarray(
        np.broadcast_to(np.asarray(r, dtype=float).reshape(-1, 3, 3), (n, 3, 3))
    )
    return p, r


def _capsule_axis(
    mesh: TriangleMesh, p: FloatArray, r: FloatArray
) -> tuple[FloatArray, FloatArray]:
    a, b = mesh.axis_mm
    return p + r @ a, p + r @ b


def _mesh_directions(
    mesh: TriangleMesh, rotations: FloatArray
) -> Callable[[NDArray[np.intp]], FloatArray]:
    """Depth directions of a posed mesh: its frame axes (both signs) and hull normals."""
    local = np.concatenate([np.eye(3), -np.eye(3), mesh.hull_normals], axis=0)

    def dirs(lanes: NDArray[np.intp]) -> FloatArray:
        return np.asarray(np.einsum("nij,dj->ndi", rotations[lanes], local), dtype=float)

    return dirs


# ----------------------------------------------------------------- the clearances


def mesh_segment_clearance_mm(
    mesh: TriangleMesh,
    a_mm: ArrayLike,
    b_mm: ArrayLike,
    positions_mm: ArrayLike | None = None,
    rotations: ArrayLike | None = None,
    refine_below_mm: float = np.inf,
) -> FloatArray:
    """Signed clearance of segments (points when ``a == b``) from the mesh's hull.

    Parameters
    ----------
    mesh : TriangleMesh
    a_mm, b_mm : (M, 3) float
        Segment ends in the base frame.
    positions_mm, rotations : (M, 3), (M, 3, 3) float, optional
        Pose of the mesh per lane (default: identity, a bone mesh).
    refine_below_mm : float
        Lanes whose bounding-capsule bound is at least this keep it.

    Returns
    -------
    (M,) float
        Never above the true signed distance to the mesh (see the module docstring);
        subtract a capsule's radius for a rod.
    """
    a = np.asarray(a_mm, dtype=float).reshape(-1, 3)
    b = np.asarray(b_mm, dtype=float).reshape(-1, 3)
    n = a.shape[0]
    p, r = _poses(n, positions_mm, rotations)
    c0, c1 = _capsule_axis(mesh, p, r)
    out = np.asarray(segment_segment_distance_mm(a, b, c0, c1) - mesh.capsule_radius_mm)
    near = np.flatnonzero(out < refine_below_mm)
    if near.size:
        an, bn, pn, rn = a[near], b[near], p[near], r[near]
        x0 = 0.5 * (an + bn) - (pn + np.einsum("nij,j->ni", rn, mesh.hull_vertices_mm.mean(0)))
        dirs = _mesh_directions(mesh, rn)
        lower, _ = gjk_lower_bound_mm(segment_support(an, bn), hull_support(mesh, pn, rn), x0, dirs)
        out = out.copy()
        out[near] = lower
    return np.asarray(out, dtype=float)


def mesh_point_clearance_mm(
    mesh: TriangleMesh,
    points_mm: ArrayLike,
    positions_mm: ArrayLike | None = None,
    rotations: ArrayLike | None = None,
    refine_below_mm: float = np.inf,
) -> FloatArray:
    """Signed distance of points ``(M, 3)`` from the mesh's hull (see
    :func:`mesh_segment_clearance_mm`); subtract a sphere's radius for a sphere."""
    q = np.asarray(points_mm, dtype=float).reshape(-1, 3)
    return mesh_segment_clearance_mm(mesh, q, q, positions_mm, rotations, refine_below_mm)


def mesh_cylinder_clearance_mm(
    mesh: TriangleMesh,
    e0_mm: ArrayLike,
    e1_mm: ArrayLike,
    radius_mm: float,
    positions_mm: ArrayLike | None = None,
    rotations: ArrayLike | None = None,
    refine_below_mm: float = np.inf,
) -> FloatArray:
    """Signed clearance of capped cylinders (end-disc centres ``(M, 3)``) from the mesh's hull.

    Returns
    -------
    (M,) float
        Never above the true signed distance to the mesh.
    """
    e0 = np.asarray(e0_mm, dtype=float).reshape(-1, 3)
    n = max(
        e0.shape[0], 1 if positions_mm is None else np.asarray(positions_mm).reshape(-1, 3).shape[0]
    )
    e0 = np.ascontiguousarray(np.broadcast_to(e0, (n, 3)))
    e1 = np.ascontiguousarray(
        np.broadcast_to(np.asarray(e1_mm, dtype=float).reshape(-1, 3), (n, 3))
    )
    p, r = _poses(n, positions_mm, rotations)
    c0, c1 = _capsule_axis(mesh, p, r)
    out = np.asarray(
        segment_segment_distance_mm(e0, e1, c0, c1) - mesh.capsule_radius_mm - radius_mm
    )
    near = np.flatnonzero(out < refine_below_mm)
    if near.size:
        e0n, e1n, pn, rn = e0[near], e1[near], p[near], r[near]
        x0 = 0.5 * (e0n + e1n) - (pn + np.einsum("nij,j->ni", rn, mesh.hull_vertices_mm.mean(0)))
        axis = e1n - e0n
        mesh_dirs = _mesh_directions(mesh, rn)

        def dirs(lanes: NDArray[np.intp]) -> FloatArray:
            ax = axis[lanes, None, :]
            return np.concatenate([mesh_dirs(lanes), ax, -ax], axis=1)

        lower, _ = gjk_lower_bound_mm(
            cylinder_support(e0n, e1n, radius_mm), hull_support(mesh, pn, rn), x0, dirs
        )
        out = out.copy()
        out[near] = lower
    return np.asarray(out, dtype=float)


def mesh_mesh_clearance_mm(
    mesh_a: TriangleMesh,
    positions_a_mm: ArrayLike | None,
    rotations_a: ArrayLike | None,
    mesh_b: TriangleMesh,
    positions_b_mm: ArrayLike | None = None,
    rotations_b: ArrayLike | None = None,
    n: int | None = None,
    refine_below_mm: float = np.inf,
) -> FloatArray:
    """Signed clearance of two meshes' hulls at per-lane poses (``None``: identity).

    Returns
    -------
    (N,) float
        Never above the true signed distance of the meshes.
    """
    sizes = [
        np.asarray(x).reshape(-1, 3).shape[0]
        for x in (positions_a_mm, positions_b_mm)
        if x is not None
    ]
    m = n if n is not None else max(sizes, default=1)
    pa, ra = _poses(m, positions_a_mm, rotations_a)
    pb, rb = _poses(m, positions_b_mm, rotations_b)
    a0, a1 = _capsule_axis(mesh_a, pa, ra)
    b0, b1 = _capsule_axis(mesh_b, pb, rb)
    out = np.asarray(
        segment_segment_distance_mm(a0, a1, b0, b1)
        - mesh_a.capsule_radius_mm
        - mesh_b.capsule_radius_mm
    )
    near = np.flatnonzero(out < refine_below_mm)
    if near.size:
        pan, ran, pbn, rbn = pa[near], ra[near], pb[near], rb[near]
        ca = pan + np.einsum("nij,j->ni", ran, mesh_a.hull_vertices_mm.mean(0))
        cb = pbn + np.einsum("nij,j->ni", rbn, mesh_b.hull_vertices_mm.mean(0))
        dirs_a, dirs_b = _mesh_directions(mesh_a, ran), _mesh_directions(mesh_b, rbn)

        def dirs(lanes: NDArray[np.intp]) -> FloatArray:
            return np.concatenate([dirs_a(lanes), dirs_b(lanes)], axis=1)

        lower, _ = gjk_lower_bound_mm(
            hull_support(mesh_a, pan, ran), hull_support(mesh_b, pbn, rbn), ca - cb, dirs
        )
        out = out.copy()
        out[near] = lower
    return np.asarray(out, dtype=float)
