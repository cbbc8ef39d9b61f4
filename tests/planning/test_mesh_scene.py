"""A cylinder given as an STL in the planner's validity and in the certificate."""

from __future__ import annotations

from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from app.schemas.case import load_case
from app.services.cases import problem_from_case
from planning.certify import state_margins
from planning.collision import cylinder_cylinder_clearance_mm
from planning.mesh import GJK_REL_TOL, GJK_TOL_MM
from planning.scene import tapered_margin_mm
from planning.validity import REFINE_BELOW_MM, StateValidator, make_validators

ROOT = Path(__file__).resolve().parents[2]
SAGITTA_MM = 11.0 * (1.0 - np.cos(np.pi / 64))  # the 64-gon inscribed in the 11 mm cylinder


@pytest.fixture(scope="module")
def scenes():  # type: ignore[no-untyped-def]
    cyl = problem_from_case(load_case(ROOT / "examples" / "docking_bayonet.json"))
    mesh = problem_from_case(load_case(ROOT / "examples" / "mesh_fragment" / "case.json"))
    assert mesh.scene.fragment is not None and mesh.scene.fragment.mesh is not None
    return cyl, mesh


def _poses(n: int) -> tuple[np.ndarray, np.ndarray]:
    rng = np.random.default_rng(11)
    p = rng.uniform([-20.0, -25.0, 570.0], [50.0, 25.0, 630.0], (n, 3))
    return p, Rotation.from_rotvec(rng.normal(0.0, 0.2, (n, 3))).as_matrix()


def test_planner_solid_clearances_match_the_cylinder_within_the_tessellation(scenes) -> None:  # type: ignore[no-untyped-def]
    cyl, mesh = scenes
    p, r = _poses(150)
    bone = cyl.scene.bone
    taper = tapered_margin_mm(cyl.scene, p, bone.safety_distance_mm)
    a = StateValidator(cyl.scene).check(p, r)
    b = StateValidator(mesh.scene).check(p, r)
    got = b.fragment_bone_clearance_mm + taper  # the bare solid-solid figure
    b0, b1 = np.array([0.0, 0.0, bone.z_min_mm]), np.array([0.0, 0.0, bone.z_max_mm])
    lo, up = cylinder_cylinder_clearance_mm(p, p - 60.0 * r[:, :, 2], 11.0, b0, b1, 11.0)
    near = (lo > 0.0) & (lo < 15.0)
    assert near.sum() > 30
    # the prism lies inside the cylinder: never above the cylinder's clearance plus the
    # sagitta, never below its certified lower bound by more than GJK's stopping rule
    assert np.all(got[near] <= up[near] + SAGITTA_MM + 1e-7)
    assert np.all(got[near] >= lo[near] - GJK_TOL_MM - GJK_REL_TOL * got[near] - 1e-7)
    # validity agrees except near contact
    differ = a.valid != b.valid
    assert np.all(np.abs(a.fragment_bone_clearance_mm[differ]) < 0.5)


def test_certificate_solid_clearance_matches_the_cylinder_within_0p01_mm(scenes) -> None:  # type: ignore[no-untyped-def]
    cyl, mesh = scenes
    p, r = _poses(150)
    a = state_margins(cyl.scene, p, r)["bone_clearance"]
    b = state_margins(mesh.scene, p, r)["bone_clearance"]
    near = (a > 0.0) & (a < 15.0)
    assert near.sum() > 30
    assert np.all(b[near] >= a[near] - 0.01)
    assert np.all(b[near] <= a[near] + SAGITTA_MM + 0.01)


def _bone_mesh_scene(scene):  # type: ignore[no-untyped-def]
    import trimesh

    from planning.mesh import TriangleMesh

    bone = scene.bone
    tm = trimesh.creation.cylinder(radius=bone.radius_mm, height=100.0, sections=64)
    tm.apply_translation([0.0, 0.0, 650.0])
    return replace(scene, bone=replace(bone, mesh=TriangleMesh(tm.vertices, tm.faces)))


@pytest.mark.parametrize("fragment", ["cylinder", "mesh"])
def test_bone_as_stl_matches_the_bone_cylinder(scenes, fragment: str) -> None:  # type: ignore[no-untyped-def]
    cyl, mesh = scenes
    base = cyl.scene if fragment == "cylinder" else mesh.scene
    with_mesh = _bone_mesh_scene(base)
    p, r = _poses(120)
    a = StateValidator(cyl.scene).check(p, r)
    b = StateValidator(with_mesh).check(p, r)
    band = 2.0 * SAGITTA_MM + 1e-3
    for name in ("bone_clearance_mm", "fragment_bone_clearance_mm"):
        x, y = getattr(a, name), getattr(b, name)
        near = (x > 0.0) & (x < 15.0)
        assert near.sum() > 20
        assert np.all(y[near] >= x[near] - GJK_TOL_MM - GJK_REL_TOL * y[near] - 0.7)
        assert np.all(y[near] <= x[near] + band + 0.7)
    rod_a, rod_b = a.rod_bone_clearance_mm, b.rod_bone_clearance_mm
    # rod clearances are exact below REFINE_BELOW_MM; farther, both are lower bounds that
    # stay above it (the cylinder's from a cheap xy screen), so only that is compared
    exact = rod_a < REFINE_BELOW_MM
    assert np.all(rod_b[exact] <= rod_a[exact] + band)
    assert np.all(rod_b[~exact] >= REFINE_BELOW_MM - band)
    # the certificate: its own hull, within 0.01 mm plus the tessellation
    ca = state_margins(cyl.scene, p, r)
    cb = state_margins(with_mesh, p, r)
    x, y = ca["bone_clearance"], cb["bone_clearance"]
    near = (x > 0.0) & (x < 15.0)
    assert np.all(y[near] >= x[near] - 0.01) and np.all(y[near] <= x[near] + band + 0.01)
    # the point model along segments agrees with the cylinder's exact test off the band
    mv_a, mv_b = make_validators(cyl.scene), make_validators(with_mesh)
    p1 = p + np.random.default_rng(2).normal(0.0, 8.0, p.shape)
    ok_a, ok_b = mv_a.point_model_ok(p, p1), mv_b.point_model_ok(p, p1)
    assert np.all(ok_b <= ok_a + (a.bone_clearance_mm < band))
