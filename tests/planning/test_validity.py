"""State and motion validity over a scene: golden numbers, reasons, motion soundness."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy.spatial.transform import Rotation, Slerp

from planning.errors import InvalidInputError
from planning.pose import Pose, interpolate
from planning.robot import HexapodGeometry, default_geometry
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


# ------------------------------------------------------ the whole robot, true offsets

BIG_BOX = Box(np.array([-50.0, -50, 500]), np.array([50.0, 50, 700]))
RINGED = HexapodGeometry.from_rings(rod_diameter_mm=20.0, ring_tube_radius_mm=8.0)


def _rod_tip(pose: Pose, rod: int, g: HexapodGeometry = RINGED) -> np.ndarray:
    return np.asarray(pose.position_mm + pose.rotation @ g.platform_joints_mm[rod])


def test_rod_sphere_clearance_is_exact_and_inclusive():
    """A sphere beside rod 3's midpoint: clearance = axis distance - radii, 0 is valid."""
    tip = _rod_tip(GOAL, 2)
    base = RINGED.base_joints_mm[2]
    axis = (tip - base) / np.linalg.norm(tip - base)
    side = np.cross(axis, [0.0, 0.0, 1.0])
    side /= np.linalg.norm(side)
    mid = 0.5 * (tip + base)
    for gap, valid in ((-3.0, False), (0.0, True), (2.0, True)):
        c = mid + (10.0 + 4.0 + gap) * side
        scene = Scene(workspace=BIG_BOX, geometry=RINGED, spheres=(Sphere(c, 4.0, "vessel"),))
        sv = StateValidator(scene)
        chk = sv.check(GOAL.position_mm, GOAL.rotation)
        assert chk.rod_sphere_clearance_mm[0, 2, 0] == pytest.approx(gap, abs=1e-9)
        assert bool(chk.valid[0]) is valid
        if not valid:
            assert "rod 3 passes 3.000 mm inside keep-out sphere 0 'vessel'" in sv.reason(GOAL)


def test_rings_are_tori_and_off_by_default():
    """A sphere just under the moving ring's tube: invalid with rings, valid without."""
    u = GOAL.rotation[:, 0]
    c = GOAL.position_mm + (RINGED.platform_ring_radius_mm + 30.0) * u  # beside the ring
    c = c - np.array([0.0, 0.0, 10.0])
    # centre-circle distance hypot(30, 10) = 31.623; minus tube 8 and radius 25: -1.377
    sphere = Sphere(c, 25.0, "muscle")
    ringed = StateValidator(Scene(workspace=BIG_BOX, geometry=RINGED, spheres=(sphere,)))
    chk = ringed.check(GOAL.position_mm, GOAL.rotation)
    assert chk.ring_sphere_clearance_mm[0, 1, 0] == pytest.approx(np.hypot(30, 10) - 33.0)
    assert not chk.valid[0]
    assert "the moving ring passes 1.377 mm inside keep-out sphere 0 'muscle'" in ringed.reason(
        GOAL
    )
    plain = HexapodGeometry.from_rings(rod_diameter_mm=20.0)
    assert not plain.rings_modelled
    off = StateValidator(Scene(workspace=BIG_BOX, geometry=plain, spheres=(sphere,)))
    assert np.isinf(off.check(GOAL.position_mm, GOAL.rotation).ring_sphere_clearance_mm).all()
    # the base ring is fixed: a sphere on it makes every pose invalid, naming it
    on_base = Sphere(np.array([RINGED.base_ring_radius_mm, 0.0, 0.0]), 5.0, "skin")
    sv = StateValidator(Scene(workspace=BIG_BOX, geometry=RINGED, spheres=(on_base,)))
    assert not sv.is_valid(GOAL) and not sv.is_valid(START)
    assert "the base ring passes 13.000 mm inside keep-out sphere 0 'skin'" in sv.reason(GOAL)


def test_rods_against_the_offset_bone_and_the_fragment():
    """A bone placed across rod 1, and a fat fragment reaching rod 1's platform joint."""
    tip = _rod_tip(GOAL, 0)
    base = RINGED.base_joints_mm[0]
    mid = 0.5 * (tip + base)
    bone = BoneCylinder(mid[:2], 5.0, mid[2] - 20.0, mid[2] + 20.0, safety_distance_mm=1.0)
    sv = StateValidator(Scene(workspace=BIG_BOX, geometry=RINGED, bone=bone))
    chk = sv.check(GOAL.position_mm, GOAL.rotation)
    assert chk.rod_bone_clearance_mm[0, 0] < -15.0  # axis through the bone's axis
    assert "rod 1 passes" in sv.reason(GOAL) and "inside the proximal bone cylinder" in sv.reason(
        GOAL
    )
    fat = FragmentCylinder(160.0, 30.0, safety_distance_mm=2.0)
    sv2 = StateValidator(Scene(workspace=BIG_BOX, geometry=RINGED, fragment=fat))
    chk2 = sv2.check(GOAL.position_mm, GOAL.rotation)
    assert (chk2.rod_fragment_clearance_mm[0] < 0).all()  # every joint inside the fragment
    assert "rod 1 passes" in sv2.reason(GOAL) and "inside the fragment cylinder" in sv2.reason(GOAL)


def test_bone_offset_grows_the_end_face_and_tapers_at_dock_points():
    """Point model: 0.3 mm below the bone's end face with a 0.5 mm offset."""
    bone = BoneCylinder(np.array([0.0, 0.0]), 5.0, 600.0, 700.0, safety_distance_mm=0.5)
    below = Pose.from_euler_deg([0, 0, 599.7], [0, 0, 0])
    sv = StateValidator(Scene(workspace=BIG_BOX, bone=bone))
    chk = sv.check(below.position_mm, below.rotation)
    assert chk.bone_clearance_mm[0] == pytest.approx(0.3 - 0.5)
    assert not chk.valid[0]
    assert "inside the proximal bone cylinder offset by its safety distance 0.5 mm" in sv.reason(
        below
    )
    # rounded edge: 0.4 mm beyond the rim diagonally is sqrt(0.32) < 0.5 from the solid
    edge = Pose.from_euler_deg([5.0 + 0.4 / np.sqrt(2), 0, 600 - 0.4 / np.sqrt(2)], [0, 0, 0])
    assert not sv.is_valid(edge)
    # a dock point at ``below``: the margin tapers to 0 there (0.5 per mm away)
    docked = StateValidator(
        Scene(workspace=BIG_BOX, bone=bone, dock_points_mm=(below.position_mm,))
    )
    assert docked.is_valid(below)
    assert docked.check(below.position_mm, below.rotation).bone_clearance_mm[0] == pytest.approx(
        0.3
    )


def test_fragment_offsets_against_bone_and_spheres():
    bone = BoneCylinder(np.array([0.0, 0.0]), 12.0, 600.0, 700.0, safety_distance_mm=0.5)
    frag = FragmentCylinder(12.0, 60.0, safety_distance_mm=0.25)
    low = Pose.from_euler_deg([0, 0, 599.0], [0, 0, 0])  # 1 mm below the bone's face
    sv = StateValidator(Scene(workspace=BIG_BOX, bone=bone, fragment=frag))
    chk = sv.check(low.position_mm, low.rotation)
    assert chk.fragment_bone_clearance_mm[0] == pytest.approx(1.0 - 0.5 - 0.25, abs=1e-6)
    assert chk.valid[0]
    lower = Pose.from_euler_deg([0, 0, 599.5], [0, 0, 0])
    assert not sv.is_valid(lower)  # 0.5 mm apart < 0.75 mm of offsets
    sphere = Sphere(np.array([0.0, 0.0, 599.0 - 60.0 - 5.2]), 5.0, "nerve")  # 0.2 mm off
    sv2 = StateValidator(Scene(workspace=BIG_BOX, spheres=(sphere,), fragment=frag))
    c2 = sv2.check(low.position_mm, low.rotation)
    assert c2.fragment_sphere_clearance_mm[0, 0] == pytest.approx(0.2 - 0.25)
    assert "fragment safety distance 0.25 mm" in sv2.reason(low)


def test_touching_a_sphere_is_valid_like_the_certificate():
    sphere = Sphere(np.array([0.0, 0.0, 580.0]), 20.0)
    mv = make_validators(Scene(workspace=BIG_BOX, spheres=(sphere,)))
    assert mv.states.check(GOAL.position_mm, GOAL.rotation).sphere_clearance_mm[0, 0] == 0.0
    assert mv.states.is_valid(GOAL)
    side = Pose.from_euler_deg([20, 0, 600], [0, 0, 0])
    assert mv.check_motion(GOAL, side) or not mv.states.is_valid(side)


@settings(max_examples=25, deadline=None)
@given(coord, coord, z, coord, coord, z, ang, ang, ang)
def test_rods_and_rings_certified_motions_are_dense_valid(x0, y0, z0, x1, y1, z1, a, b, c):
    """Rings and rods near obstacles: a motion the validator passes is dense-valid."""
    tip = _rod_tip(GOAL, 0)
    mid = 0.5 * (tip + RINGED.base_joints_mm[0])
    scene = Scene(
        workspace=Box(np.array([-35.0, -35, 540]), np.array([45.0, 45, 620])),
        geometry=RINGED,
        spheres=(
            Sphere(mid + np.array([0.0, 0.0, 24.0]), 4.0, "rod"),
            Sphere(GOAL.position_mm + np.array([0.0, 178.0, 0.0]), 6.0, "ring"),
        ),
        bone=BoneCylinder(np.array([0.0, 0.0]), 8.0, 420.0, 470.0, safety_distance_mm=0.5),
        fragment=FragmentCylinder(6.0, 40.0, safety_distance_mm=0.5),
    )
    mv = make_validators(scene)
    p = Pose.from_euler_deg([x0, y0, z0], [a, b, c])
    q = Pose.from_euler_deg([x1, y1, z1], [c, a, b])
    ok = mv.check_motion(p, q)
    n = int(np.ceil(max(np.linalg.norm(q.position_mm - p.position_mm) / 0.05, 1200)))
    pos, rot = interpolate(p, q, np.linspace(0, 1, n + 1))
    if ok:
        assert StateValidator(scene).check(pos, rot).valid.all()


def test_docking_approach_with_a_bone_offset_is_valid_and_a_lateral_one_is_not():
    """A straight approach to a docked goal keeps the tapered offset (clearance d >= d / 2);
    sliding in along the bone's end face does not (clearance 0 < the taper)."""
    bone = BoneCylinder(np.array([0.0, 0.0]), 12.0, 600.0, 700.0, safety_distance_mm=0.5)
    scene = Scene(
        workspace=BIG_BOX,
        bone=bone,
        fragment=FragmentCylinder(11.0, 50.0),
        dock_points_mm=(GOAL.position_mm,),
    )
    mv = make_validators(scene)
    below = Pose.from_euler_deg([2.0, 2.0, 580.0], [3, 4, 5])
    assert mv.check_motion(below, GOAL)
    beside = Pose.from_euler_deg([30.0, 0.0, 600.0], [0, 0, 0])
    assert mv.states.is_valid(beside)  # 7 mm from the bone's side
    assert not mv.check_motion(beside, GOAL)
    # far from the dock point the full 0.5 mm offset holds, face included
    far = Scene(workspace=BIG_BOX, bone=bone, fragment=FragmentCylinder(11.0, 50.0))
    assert not StateValidator(far).is_valid(Pose.from_euler_deg([0, 0, 599.6], [0, 0, 0]))
    assert StateValidator(far).is_valid(Pose.from_euler_deg([0, 0, 599.5], [0, 0, 0]))
