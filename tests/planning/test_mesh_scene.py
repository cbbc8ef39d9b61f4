"""A cylinder given as an STL in the planner's validity and in the certificate."""

from __future__ import annotations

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
from planning.validity import StateValidator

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
