"""Meshes: loading and refusals, hull clearances against brute force, the conservative direction."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
import trimesh
from hypothesis import given, settings
from hypothesis import strategies as st
from mesh_reference import polytope_distance, signed_distance
from scipy.spatial.transform import Rotation

from planning import mesh as M
from planning._certify_mesh import CertHull, hull_hull_clearance_mm, hull_segment_clearance_mm
from planning.collision import cylinder_cylinder_clearance_mm

ELLIPSOID = trimesh.creation.icosphere(subdivisions=2, radius=1.0)
ELLIPSOID.vertices *= [10.0, 15.0, 30.0]
CONVEX = M.TriangleMesh(ELLIPSOID.vertices, ELLIPSOID.faces)
# a non-convex solid: a thick ring (its hole is inside the hull, outside the mesh)
RING = trimesh.creation.annulus(r_min=10.0, r_max=20.0, height=8.0, sections=32)
NONCONVEX = M.TriangleMesh(RING.vertices, RING.faces)
CYL = trimesh.creation.cylinder(radius=11.0, height=60.0, sections=64)
CYL.apply_translation([0.0, 0.0, -30.0])
CYL_MESH = M.TriangleMesh(CYL.vertices, CYL.faces)
SAGITTA_MM = 11.0 * (1.0 - np.cos(np.pi / 64))  # tessellation error of the 64-gon

rotations = st.integers(0, 2**31 - 1).map(lambda s: Rotation.random(random_state=s).as_matrix())
vec = st.tuples(*[st.floats(-40.0, 40.0)] * 3).map(np.array)


# ----------------------------------------------------------------------------- loading


@pytest.mark.parametrize("kind", ["stl", "stl_ascii", "ply", "obj"])
def test_every_declared_format_loads_the_same_solid(kind: str) -> None:
    data = CYL.export(file_type=kind)
    raw = data.encode() if isinstance(data, str) else data
    m = M.load_mesh(raw, "stl" if kind.startswith("stl") else kind, name="c")
    assert m.triangles == len(CYL.faces)
    assert m.volume_mm3 == pytest.approx(CYL.volume, rel=1e-6)
    assert np.allclose(m.bounds_mm, CYL.bounds, atol=1e-5)


def _refusal(data: bytes, kind: str = "stl") -> M.MeshError:
    with pytest.raises(M.MeshError) as err:
        M.load_mesh(data, kind)
    return err.value


def test_refusals_name_field_value_and_limit(monkeypatch: pytest.MonkeyPatch) -> None:
    stl = CYL.export(file_type="stl")
    e = _refusal(stl, "3mf")
    assert e.field == "file" and e.value == "3mf" and e.limit == ["stl", "ply", "obj"]
    e = _refusal(b"solid x\nthis is not an stl\n")
    assert "cannot be read" in e.message or "no triangles" in e.message
    e = _refusal(b"")
    assert "empty" in e.message
    e = _refusal(b"\0" * (M.MAX_MESH_BYTES + 1))
    assert e.value == M.MAX_MESH_BYTES + 1 and e.limit == M.MAX_MESH_BYTES
    monkeypatch.setattr(M, "MAX_MESH_TRIANGLES", 100)
    e = _refusal(stl)
    assert e.value == len(CYL.faces) and e.limit == 100 and "triangles" in e.message


def test_open_degenerate_and_nan_meshes_are_refused() -> None:
    holed = CYL.copy()
    holed.update_faces(np.arange(len(holed.faces)) != 3)
    e = _refusal(holed.export(file_type="stl"))
    assert "not watertight" in e.message and e.value > 0 and e.limit == 0
    tri = trimesh.Trimesh(CYL.vertices.copy(), CYL.faces.copy(), process=False)
    tri.vertices[tri.faces[0, 1]] = tri.vertices[tri.faces[0, 0]]  # a zero-area triangle
    e = _refusal(tri.export(file_type="stl"))
    assert "degenerate" in e.message or "watertight" in e.message
    bad = CYL.copy()
    bad.vertices[0, 0] = np.nan
    e = _refusal(bad.export(file_type="obj").encode(), "obj")
    assert "NaN" in e.message or "cannot be read" in e.message


def test_a_mesh_beyond_the_coordinate_bound_is_refused_naming_it() -> None:
    """1e308 mm coordinates are finite: they passed and overflowed in the geometry
    ("degenerate geometry", no limit named); the coordinate bound is a case's."""
    far = CYL.copy()
    far.vertices = far.vertices * 1e300
    e = _refusal(far.export(file_type="obj").encode(), "obj")
    assert e.limit == M.MAX_MESH_COORD_MM and e.value > M.MAX_MESH_COORD_MM
    assert "beyond" in e.message
    # within the bound: a 5 m tall cylinder loads
    tall = CYL.copy()
    tall.vertices = tall.vertices * 50.0
    assert M.load_mesh(tall.export(file_type="stl"), "stl").bounds_mm is not None


def test_inward_winding_is_turned_out_and_pose_flag() -> None:
    inv = CYL.copy()
    inv.invert()
    m = M.load_mesh(inv.export(file_type="stl"), "stl")
    assert m.volume_mm3 == pytest.approx(CYL.volume, rel=1e-6)
    assert M.pose_flag(m, [0.0, 0.0, -30.0], "fragment") is None
    flag = M.pose_flag(m, [0.0, 0.0, 200.0], "fragment")
    assert flag is not None and "230.0 mm" in flag


# ---------------------------------------------------------- planner: hull clearances


@settings(max_examples=40)
@given(rotations, vec, st.lists(vec, min_size=1, max_size=4))
def test_point_clearance_is_the_hull_distance_never_above(
    rot: np.ndarray, pos: np.ndarray, points: list[np.ndarray]
) -> None:
    """Convex mesh at a random rigid pose: hull clearance == brute-force signed distance
    (within the stated GJK tolerance) outside, never above it anywhere."""
    q = np.stack(points) * 2.0
    got = M.mesh_point_clearance_mm(CONVEX, q, pos[None], rot[None])
    local = (q - pos) @ rot  # R^T (q - p)
    ref = signed_distance(local, CONVEX.vertices_mm, CONVEX.faces)
    assert np.all(got <= ref + 1e-9)
    out = ref > 0
    slack = M.GJK_TOL_MM + M.GJK_REL_TOL * ref[out]
    assert np.all(got[out] >= ref[out] - slack - 1e-9)
    assert np.all(got[~out] < 0.0)


SMALL = trimesh.creation.icosphere(subdivisions=1, radius=1.0)
SMALL.vertices *= [8.0, 12.0, 20.0]
SMALL_MESH = M.TriangleMesh(SMALL.vertices, SMALL.faces)


@settings(max_examples=20)
@given(rotations, vec, vec, vec)
def test_segment_clearance_is_a_tight_lower_bound(
    rot: np.ndarray, pos: np.ndarray, a: np.ndarray, b: np.ndarray
) -> None:
    """A rod axis against the mesh: never above the dense brute-force minimum, within
    the GJK tolerance plus the sampling error of the reference when apart."""
    a, b = a * 2.0, b * 2.0
    got = float(M.mesh_segment_clearance_mm(SMALL_MESH, a[None], b[None], pos[None], rot[None])[0])
    t = np.linspace(0.0, 1.0, 401)[:, None]
    pts = ((a + t * (b - a)) - pos) @ rot
    ref = float(signed_distance(pts, SMALL_MESH.vertices_mm, SMALL_MESH.faces).min())
    assert got <= ref + 1e-9
    if ref > 0:
        step = float(np.linalg.norm(b - a)) / 400
        assert got >= ref - step - M.GJK_TOL_MM - M.GJK_REL_TOL * ref


def test_nonconvex_mesh_is_never_reported_clearer_than_it_is() -> None:
    rng = np.random.default_rng(3)
    q = rng.uniform(-30.0, 30.0, (600, 3))
    q[:100, 2] = rng.uniform(-3.0, 3.0, 100)  # many in the ring's hole
    q[:100, :2] *= 0.2
    got = M.mesh_point_clearance_mm(NONCONVEX, q)
    ref = signed_distance(q, NONCONVEX.vertices_mm, NONCONVEX.faces)
    assert np.all(got <= ref + 1e-9)
    assert np.all(got[:100] < ref[:100] - 1.0)  # the hole counts as solid: conservative


@settings(max_examples=40)
@given(rotations, vec)
def test_cylinder_as_mesh_matches_the_analytic_cylinder(rot: np.ndarray, pos: np.ndarray) -> None:
    """The 64-gon prism vs a bone cylinder agrees with cylinder-cylinder within the
    tessellation error (the prism lies inside the cylinder) and the GJK tolerance."""
    p = np.array([0.0, 0.0, 640.0]) + pos
    b0, b1 = np.array([0.0, 0.0, 600.0]), np.array([0.0, 0.0, 700.0])
    got = float(M.mesh_cylinder_clearance_mm(CYL_MESH, b0, b1, 11.0, p[None], rot[None])[0])
    lo, up = cylinder_cylinder_clearance_mm(
        p[None], (p - 60.0 * rot[:, 2])[None], 11.0, b0, b1, 11.0
    )
    if lo[0] > 0:  # apart: bracketed
        assert got <= up[0] + SAGITTA_MM + 1e-7
        assert got >= lo[0] - M.GJK_TOL_MM - M.GJK_REL_TOL * max(got, 0.0) - 1e-7
    else:  # overlapping cylinders: the prism's figure is negative or within the sagitta
        assert got <= SAGITTA_MM + 1e-7


def test_mesh_mesh_clearance_against_brute_force() -> None:
    rng = np.random.default_rng(5)
    small = trimesh.creation.icosphere(subdivisions=1, radius=8.0)
    a = M.TriangleMesh(small.vertices, small.faces)
    for _ in range(8):
        rot = Rotation.random(random_state=int(rng.integers(1 << 30))).as_matrix()
        pos = rng.uniform(-40.0, 40.0, 3)
        got = float(M.mesh_mesh_clearance_mm(a, pos[None], rot[None], CONVEX)[0])
        va = small.vertices @ rot.T + pos
        overlap = bool(np.any(signed_distance(va, CONVEX.vertices_mm, CONVEX.faces) < 0))
        if overlap:
            assert got < 0.0
            continue
        ref = polytope_distance(va, small.faces, CONVEX.vertices_mm, CONVEX.faces)
        assert got <= ref + 1e-9
        assert got >= ref - M.GJK_TOL_MM - M.GJK_REL_TOL * ref


def test_penetration_depth_is_never_understated() -> None:
    rng = np.random.default_rng(8)
    q = rng.uniform(-8.0, 8.0, (300, 3))
    got = M.mesh_point_clearance_mm(CONVEX, q)
    ref = signed_distance(q, CONVEX.vertices_mm, CONVEX.faces)
    inside = ref < 0
    assert inside.sum() > 100
    assert np.all(got[inside] <= ref[inside] + 1e-9)  # depth >= the true depth


# ----------------------------------------------------------- certificate: its own hull


@settings(max_examples=40)
@given(rotations, vec, st.lists(vec, min_size=1, max_size=4))
def test_certificate_point_clearance_within_0p01_mm_of_brute_force(
    rot: np.ndarray, pos: np.ndarray, points: list[np.ndarray]
) -> None:
    h = CertHull.of(CONVEX.vertices_mm)
    q = np.stack(points) * 2.0
    n = q.shape[0]
    got = hull_segment_clearance_mm(
        h, q, q, np.broadcast_to(pos, (n, 3)), np.broadcast_to(rot, (n, 3, 3))
    )
    ref = signed_distance((q - pos) @ rot, CONVEX.vertices_mm, CONVEX.faces)
    assert np.all(got <= ref + 1e-9)
    assert np.all(np.abs(got - ref)[ref > 0] <= 0.01)
    assert np.all(got[ref <= 0] <= 0.0)


def test_certificate_hull_hull_within_0p01_mm_of_brute_force() -> None:
    rng = np.random.default_rng(9)
    small = trimesh.creation.icosphere(subdivisions=1, radius=8.0)
    ha, hb = CertHull.of(small.vertices), CertHull.of(CONVEX.vertices_mm)
    checked = 0
    for _ in range(12):
        rot = Rotation.random(random_state=int(rng.integers(1 << 30))).as_matrix()
        pos = rng.uniform(-40.0, 40.0, 3)
        got = float(hull_hull_clearance_mm(ha, pos[None], rot[None], hb)[0])
        va = small.vertices @ rot.T + pos
        if np.any(signed_distance(va, CONVEX.vertices_mm, CONVEX.faces) < 0):
            assert got < 0.0
            continue
        ref = polytope_distance(va, small.faces, CONVEX.vertices_mm, CONVEX.faces)
        assert ref - 0.01 <= got <= ref + 1e-9
        checked += 1
    assert checked >= 5


def test_certificate_and_planner_hulls_are_separate_code() -> None:
    import planning._certify_mesh as cm

    src = Path(cm.__file__).read_text(encoding="utf-8")
    assert "planning.mesh" not in src and "planning.collision" not in src
