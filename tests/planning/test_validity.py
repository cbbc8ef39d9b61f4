"""State and motion validity over a scene: golden numbers, reasons, motion soundness."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy.spatial.transform import Rotation, Slerp

from planning.errors import InvalidInputError
from planning.pose import Pose, interpolate
from planning.robot import default_geometry
from planning.scene import BoneCylinder, Box, FragmentCylinder, Scene, Sphere
from planning.validity import (
    Resolution,
    StateValidator,
    _quat_xyzw_from_matrix,
    make_validators,
    slerp_rotations,
)

START = Pose.from_euler_deg([10, 10, 560], [12, 15, 10])
GOAL = Pose.from_euler_deg([0, 0, 600], [0, 0, 0])


def paper_scene(**kw) -> Scene:
    return Scene(
        workspace=Box(np.array([-35.0, -35, 540]), np.array([45.0, 45, 620])),
        spheres=(Sphere(np.array([5.0, 5, 580]), 7.5, "keep-out"),),
        **kw,
    )


def test_paper_ends_valid_with_golden_clearance():
    sv = StateValidator(paper_scene())
    assert sv.is_valid(START) and sv.is_valid(GOAL)
    assert sv.clearance_mm(START) == pytest.approx(np.sqrt(450.0) - 7.5, abs=1e-12)
    assert sv.reason(START) == ""


def test_reason_names_the_sphere():
    sv = StateValidator(paper_scene())
    inside = Pose.from_euler_deg([5, 5, 582], [0, 0, 0])
    assert not sv.is_valid(inside)
    assert "keep-out sphere 0 (keep-out)" in sv.reason(inside, "the start pose")
    assert sv.clearance_mm(inside) == pytest.approx(-5.5)


def test_reason_names_the_workspace_rod_and_hinge():
    scene = Scene(workspace=Box(np.array([-500.0, -500, 0]), np.array([500.0, 500, 1200])))
    sv = StateValidator(scene)
    far = Pose.from_euler_deg([0, 0, 900], [0, 0, 0])
    assert "exceeds the 800 mm maximum" in sv.reason(far)
    tilted = Pose.from_euler_deg([300, 0, 560], [0, 60, 0])
    why = sv.reason(tilted)
    assert "hinge" in why or "rod" in why
    out = Pose.from_euler_deg([0, 0, 1300], [0, 0, 0])
    assert "outside the workspace" in StateValidator(scene).reason(out)


def test_rods_touch_with_thick_rods():
    g = default_geometry()
    thick = type(g)(
        base_joints_mm=g.base_joints_mm,
        platform_joints_mm=g.platform_joints_mm,
        rod_diameter_mm=200.0,
    )
    sv = StateValidator(paper_scene(geometry=thick))
    assert not sv.is_valid(GOAL)
    assert "rods" in sv.reason(GOAL) and "touch" in sv.reason(GOAL)


def test_bone_point_model_eq1():
    scene = paper_scene(bone=BoneCylinder(np.array([0.0, 0.0]), 5.0, 600.0, 700.0))
    sv = StateValidator(scene)
    assert sv.is_valid(GOAL)  # on the end face z = z_min: eq. 1 is strict
    inside = Pose.from_euler_deg([0, 0, 610], [0, 0, 0])
    assert not StateValidator(
        Scene(
            workspace=Box(np.array([-50.0, -50, 500]), np.array([50.0, 50, 700])), bone=scene.bone
        )
    ).is_valid(inside)
    mv = make_validators(scene)
    up = Pose.from_euler_deg([0, 0, 619], [0, 0, 0])
    assert not mv.check_motion(GOAL, up)  # enters the bone


def test_solid_model_docking_contact_is_valid_and_penetration_is_not():
    scene = Scene(
        workspace=Box(np.array([-50.0, -50, 500]), np.array([50.0, 50, 700])),
        bone=BoneCylinder(np.array([0.0, 0.0]), 12.0, 600.0, 700.0),
        fragment=FragmentCylinder(12.0, 60.0),
    )
    sv = StateValidator(scene)
    assert sv.is_valid(GOAL)
    c = sv.check(GOAL.position_mm, GOAL.rotation)
    assert abs(c.fragment_bone_clearance_mm[0]) < 1e-9
    # tilted at the goal: the rim dips into the proximal cylinder
    tilt = Pose.from_euler_deg([0, 0, 600], [0, 10, 0])
    assert not sv.is_valid(tilt)
    assert "penetrates the proximal bone cylinder" in sv.reason(tilt)
    # fragment cylinder hits a sphere beside it although the reference point is clear
    scene2 = Scene(
        workspace=Box(np.array([-50.0, -50, 500]), np.array([50.0, 50, 700])),
        spheres=(Sphere(np.array([15.0, 0, 570]), 5.0),),
        fragment=FragmentCylinder(12.0, 60.0),
    )
    sv2 = StateValidator(scene2)
    assert sv2.check(GOAL.position_mm, GOAL.rotation).sphere_clearance_mm[0, 0] > 0
    assert not sv2.is_valid(GOAL)
    assert "fragment cylinder penetrates keep-out sphere 0" in sv2.reason(GOAL)


def test_straight_line_blocked_and_detour_free():
    mv = make_validators(paper_scene())
    assert not mv.check_motion(START, GOAL)
    via = Pose.from_euler_deg([-10, 15, 580], [6, 7, 5])
    assert mv.check_motion(START, via) and mv.check_motion(via, GOAL)
    assert mv.motions_checked == 3 and mv.states_checked > 0


def test_resolution_bounds():
    with pytest.raises(InvalidInputError):
        Resolution(0.6)
    with pytest.raises(InvalidInputError):
        Resolution(0.5, np.deg2rad(1.0))
    assert Resolution().rotation_deg == pytest.approx(0.5)


def test_quaternions_and_slerp_match_scipy():
    r = Rotation.random(200, random_state=3)
    q = _quat_xyzw_from_matrix(r.as_matrix())
    ref = r.as_quat()
    sign = np.sign(np.sum(q * ref, axis=1))[:, None]
    np.testing.assert_allclose(q * sign, ref, atol=1e-12)
    a, b = Rotation.random(2, random_state=4)
    t = np.linspace(0, 1, 11)
    ours = slerp_rotations(a.as_matrix()[None], b.as_matrix()[None], t, np.zeros(11, int))
    theirs = Slerp([0, 1], Rotation.concatenate([a, b]))(t).as_matrix()
    np.testing.assert_allclose(ours, theirs, atol=1e-12)


coord = st.floats(-30.0, 40.0)
z = st.floats(545.0, 615.0)
ang = st.floats(-20.0, 20.0)


@settings(max_examples=40, deadline=None)
@given(coord, coord, z, coord, coord, z, ang, ang, ang)
def test_valid_motion_is_valid_under_dense_independent_check(x0, y0, z0, x1, y1, z1, a, b, c):
    """A motion the validator passes is valid at every state 0.05 mm / 0.05 deg apart."""
    scene = paper_scene(fragment=FragmentCylinder(6.0, 40.0))
    mv = make_validators(scene)
    p = Pose.from_euler_deg([x0, y0, z0], [a, b, c])
    q = Pose.from_euler_deg([x1, y1, z1], [c, a, b])
    ok = mv.check_motion(p, q)
    n = int(np.ceil(max(np.linalg.norm(q.position_mm - p.position_mm) / 0.05, 1200)))
    pos, rot = interpolate(p, q, np.linspace(0, 1, n + 1))
    dense = StateValidator(scene).check(pos, rot).valid
    if ok:  # (a rejected motion may be dense-valid: the checks are conservative)
        assert dense.all()
