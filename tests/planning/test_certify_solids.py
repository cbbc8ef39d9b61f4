"""The certificate's solid geometry: exact solid-solid clearance, true offsets, rings.

The reference distances here are computed independently of the kernels: a
constrained optimisation over a point of each solid (scipy SLSQP, several starts),
for which the problem is convex, and dense sampling of ring centre lines.
"""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from motion_paths import paper_problem
from scipy.optimize import minimize, minimize_scalar
from scipy.spatial.transform import Rotation

from planning._certify_geometry import (
    CIRCLE_SAMPLES,
    capped_cylinder_sdf_mm,
    circle_bound_slack_mm,
    circle_solid_clearance_mm,
    convex_clearance_mm,
    point_torus_distance_mm,
    separating_axis_clearance_mm,
)
from planning.certify import (
    CONTACT_TOLERANCE_MM,
    CertificateLimits,
    certify_trajectory,
    pose_sequence_conditions,
    state_margins,
)
from planning.pose import Pose, interpolate
from planning.robot import rod_lengths_mm
from planning.scene import (
    BoneCylinder,
    Box,
    FragmentCylinder,
    PlanningProblem,
    Scene,
    docking_problem,
)
from planning.trajectory import fit_trajectory
from planning.units import FloatArray

PAPER = paper_problem()
LIMITS = CertificateLimits(v_max_mm_s=2.0, a_max_mm_s2=1.0)
BONE = BoneCylinder(np.array([0.0, 0.0]), 11.0, 610.0, 700.0)
FRAGMENT = FragmentCylinder(radius_mm=11.0, length_mm=40.0)


def reference_distance_mm(
    a0: FloatArray, a1: FloatArray, ra: float, b0: FloatArray, b1: FloatArray, rb: float
) -> float:
    """min |a - b| over a in cylinder A, b in cylinder B (convex; SLSQP from 6 starts)."""
    ua = a1 - a0
    la = float(np.linalg.norm(ua))
    ua = ua / la
    ub = b1 - b0
    lb = float(np.linalg.norm(ub))
    ub = ub / lb

    def cons(z: FloatArray) -> FloatArray:
        a, b = z[:3], z[3:]
        ta, tb = (a - a0) @ ua, (b - b0) @ ub
        pa, pb = a - a0 - ta * ua, b - b0 - tb * ub
        return np.array([ta, la - ta, ra**2 - pa @ pa, tb, lb - tb, rb**2 - pb @ pb])

    def f(z: FloatArray) -> float:
        return float(np.sum((z[:3] - z[3:]) ** 2))

    def jac(z: FloatArray) -> FloatArray:
        d = 2.0 * (z[:3] - z[3:])
        return np.concatenate([d, -d])

    best = np.inf
    for s in np.linspace(0.0, 1.0, 6):
        z0 = np.concatenate([a0 + s * (a1 - a0), b0 + (1.0 - s) * (b1 - b0)])
        res = minimize(
            f,
            z0,
            jac=jac,
            method="SLSQP",
            constraints=[{"type": "ineq", "fun": cons}],
            options={"ftol": 1e-15, "maxiter": 500},
        )
        if np.all(cons(res.x) > -1e-9):
            best = min(best, float(np.sqrt(res.fun)))
    return best


def _fragment_axis(p: FloatArray, rot: FloatArray) -> tuple[FloatArray, FloatArray]:
    return p, p - FRAGMENT.length_mm * rot[:, 2]


def _bone_axis() -> tuple[FloatArray, FloatArray]:
    return np.array([0.0, 0.0, BONE.z_min_mm]), np.array([0.0, 0.0, BONE.z_max_mm])


# --------------------------------------------------------------------------------------
# exact solid-solid clearance (issue 7, section 6)
# --------------------------------------------------------------------------------------

TILT = Rotation.from_euler("ZYX", [20.0, 8.0, 0.0], degrees=True).as_matrix()
"""Docking start of the issue: 20 deg rotation and 8 deg varus."""


@pytest.mark.parametrize(
    "p",
    [
        [0.0, 0.0, 608.0],  # end faces: the tilted rim under the bone's face
        [6.0, 3.0, 607.5],
        [-11.45, 17.19, 609.52],  # rim near rim, off both axes (old bound: -0.34 mm)
        [5.8, -18.1, 608.7],  # (old bound: -0.14 mm)
        [13.42, -15.5, 608.01],
        [24.0, 0.0, 620.0],  # bayonet: side by side
    ],
)
def test_tilted_docking_clearance_matches_an_exact_distance(p: list[float]) -> None:
    pos = np.array(p)
    a0, a1 = _fragment_axis(pos, TILT)
    b0, b1 = _bone_axis()
    exact = reference_distance_mm(a0, a1, 11.0, b0, b1, 11.0)
    assert exact > 0.0
    kernel = float(convex_clearance_mm(a0[None], a1[None], 11.0, b0, b1, 11.0)[0])
    assert kernel <= exact + 1e-5  # never overstates (1e-5: the reference's own accuracy)
    assert kernel >= exact - 0.01
    scene = Scene(workspace=PAPER.scene.workspace, bone=BONE, fragment=FRAGMENT)
    m = state_margins(scene, pos[None], TILT[None])
    assert m["bone_clearance"][0] == pytest.approx(kernel + CONTACT_TOLERANCE_MM, abs=1e-9)


def test_the_separating_axis_bound_was_loose_where_the_exact_distance_is_not() -> None:
    """Why the kernel changed: near the end face the old bound refused clear poses."""
    pos = np.array([[-11.45, 17.19, 609.52]])
    a0, a1 = _fragment_axis(pos[0], TILT)
    b0, b1 = _bone_axis()
    exact = reference_distance_mm(a0, a1, 11.0, b0, b1, 11.0)
    sat = float(
        separating_axis_clearance_mm(a0[None], a1[None], [11.0], b0[None], b1[None], [11.0])[0]
    )
    kernel = float(convex_clearance_mm(a0[None], a1[None], 11.0, b0, b1, 11.0)[0])
    assert exact == pytest.approx(0.30, abs=0.01)
    assert sat < exact - 0.5  # refused by the old bound (about -0.34 mm)
    assert abs(kernel - exact) < 1e-3


@settings(max_examples=40, deadline=None)
@given(
    x=st.floats(-30.0, 30.0),
    y=st.floats(-30.0, 30.0),
    z=st.floats(590.0, 625.0),
    angles=st.tuples(st.floats(-40.0, 40.0), st.floats(-30.0, 30.0), st.floats(-30.0, 30.0)),
    radius=st.floats(5.0, 15.0),
)
def test_random_tilted_poses_never_overstate_and_match_within_0_01_mm(
    x: float, y: float, z: float, angles: tuple[float, float, float], radius: float
) -> None:
    rot = Rotation.from_euler("ZYX", angles, degrees=True).as_matrix()
    pos = np.array([x, y, z])
    a0, a1 = _fragment_axis(pos, rot)
    b0, b1 = _bone_axis()
    kernel = float(convex_clearance_mm(a0[None], a1[None], radius, b0, b1, BONE.radius_mm)[0])
    exact = reference_distance_mm(a0, a1, radius, b0, b1, BONE.radius_mm)
    if exact > 1e-6:  # apart: exact within 0.01 mm, never above
        assert exact - 0.01 <= kernel <= exact + 1e-5
    else:  # touching or overlapping: a violation, never reported as clear
        assert kernel <= 1e-5


@settings(max_examples=200, deadline=None)
@given(
    gap=st.one_of(st.floats(0.0, 1e-6), st.floats(1e-6, 9e-4)),
    lateral=st.tuples(st.floats(-1e-9, 1e-9), st.floats(-1e-9, 1e-9)),
    shift=st.floats(0.0, 8.0),
    radius=st.floats(5.0, 15.0),
)
def test_coaxial_faces_near_contact_read_their_gap(
    gap: float, lateral: tuple[float, float], shift: float, radius: float
) -> None:
    """Docking end to end: the fragment's face under the bone's, parallel, radially
    overlapping, ``gap`` apart (the distance, exactly). The GJK's dual stops within its
    1e-4 mm gap and read coaxial faces 2e-7 mm apart as -8.8e-5 mm: every straight
    (axial) docking was refused at the 1e-6 mm contact tolerance. Never above the gap,
    and within 1e-9 mm of it while the GJK's bound is within SAT_BELOW_MM of contact
    (gaps to 0.9e-3 mm; beyond, the GJK's own 1e-4 mm, tested above)."""
    top = BONE.z_min_mm - gap
    a0 = np.array([[shift + lateral[0], lateral[1], top]])
    a1 = a0 - np.array([0.0, 0.0, FRAGMENT.length_mm])
    b0, b1 = _bone_axis()
    kernel = float(convex_clearance_mm(a0, a1, radius, b0, b1, BONE.radius_mm)[0])
    assert kernel <= gap + 1e-12
    assert kernel >= gap - 1e-9


def test_a_straight_docking_with_a_fixator_is_certified() -> None:
    """The fixator fuzz's case c01: a fragment 5 mm straight below the bone, coaxial, no
    rotation, docked end to end: the robot certificate refused it on every seed and every
    recovery step ("bone_clearance -7.5e-05" 0.02 s before contact)."""
    from planning.pipeline import MotionSettings, PipelineSettings, run_pipeline

    scene = Scene(
        workspace=Box(np.array([-20.0, -20.0, 570.0]), np.array([20.0, 20.0, 625.0])),
        bone=BoneCylinder(np.array([0.0, 0.0]), 11.0, 600.0, 700.0, safety_distance_mm=0.5),
        fragment=FragmentCylinder(radius_mm=11.0, length_mm=60.0),
    )
    start = Pose.from_euler_deg([0.0, 0.0, 595.0], [0.0, 0.0, 0.0])
    goal = Pose.from_euler_deg([0.0, 0.0, 600.0], [0.0, 0.0, 0.0])
    problem = docking_problem(scene, start, goal)
    settings_ = PipelineSettings(motion=MotionSettings(schedule="fixator"), recovery=())
    result = run_pipeline(problem, settings_, 0)
    assert result.motion is not None
    cert = result.motion.certificate
    bone = next(c for c in cert.conditions if c.name == "bone_clearance")
    assert cert.passed and bone.worst_margin >= 0.0
    assert result.motion.fixator is not None and result.motion.fixator.passed


point = st.tuples(st.floats(-60.0, 60.0), st.floats(-60.0, 60.0), st.floats(560.0, 760.0))


@settings(max_examples=80, deadline=None)
@given(p=point, q=point)
def test_a_rod_axis_against_the_bone_matches_the_minimum_of_the_signed_distance(
    p: tuple[float, float, float], q: tuple[float, float, float]
) -> None:
    """Rods are segments (radius 0): the SDF of a convex solid is convex along a segment."""
    a, b = np.array(p), np.array(q)
    if np.linalg.norm(b - a) < 1.0:
        return
    b0, b1 = _bone_axis()
    got = float(convex_clearance_mm(a[None], b[None], 0.0, b0, b1, BONE.radius_mm)[0])

    def sdf(s: float) -> float:
        x = a + s * (b - a)
        return float(capped_cylinder_sdf_mm(x, BONE.radius_mm, BONE.z_min_mm, BONE.z_max_mm))

    res = minimize_scalar(sdf, bounds=(0.0, 1.0), method="bounded", options={"xatol": 1e-12})
    exact = min(float(res.fun), sdf(0.0), sdf(1.0))
    if exact > 1e-9:
        assert exact - 1e-3 <= got <= exact + 1e-9
    else:
        assert got <= 1e-9


def test_overlap_is_negative_and_bounded_by_the_depth() -> None:
    # coaxial overlap by 3 mm: translational depth 3 mm
    a0 = np.array([[0.0, 0.0, 613.0]])
    a1 = np.array([[0.0, 0.0, 573.0]])
    b0, b1 = _bone_axis()
    d = float(convex_clearance_mm(a0, a1, 11.0, b0, b1, 11.0)[0])
    assert d == pytest.approx(-3.0, abs=1e-9)
    # a segment (rod axis) through the bone: clearance negative
    d = float(
        convex_clearance_mm([[-50.0, 0.0, 650.0]], [[50.0, 0.0, 650.0]], 0.0, b0, b1, 11.0)[0]
    )
    assert d < 0.0


def test_far_pairs_report_the_axis_bound_below_the_truth() -> None:
    a0 = np.array([[200.0, 0.0, 650.0]])
    a1 = np.array([[200.0, 0.0, 600.0]])
    b0, b1 = _bone_axis()
    exact = reference_distance_mm(a0[0], a1[0], 5.0, b0, b1, 11.0)
    d = float(convex_clearance_mm(a0, a1, 5.0, b0, b1, 11.0, exact_below_mm=20.0)[0])
    assert 20.0 <= d <= exact + 1e-9


# --------------------------------------------------------------------------------------
# true offsets (issue 7, section 3)
# --------------------------------------------------------------------------------------


def _straight_motion(
    problem: PlanningProblem, start: Pose, goal: Pose
) -> tuple[object, FloatArray, FloatArray]:
    """Rod trajectory fitted to IK samples of the straight start-goal motion, and its path."""
    s = np.linspace(0.0, 1.0, 61)
    pos, rot = interpolate(start, goal, s)
    lengths = rod_lengths_mm(problem.scene.geometry, pos, rot)
    traj = fit_trajectory(s * float(np.linalg.norm(goal.position_mm - start.position_mm)), lengths)
    dense_pos, dense_rot = interpolate(start, goal, np.linspace(0.0, 1.0, 4001))
    return traj, dense_pos, dense_rot


@pytest.mark.parametrize(("gap_mm", "certified"), [(0.11, False), (0.6, True)])
def test_a_fragment_passing_the_bone_end_face_keeps_the_full_offset(
    gap_mm: float, certified: bool
) -> None:
    """Issue 7 section 3: 0.11 mm under the end face with a 0.5 mm safety distance is refused."""
    bone = BoneCylinder(np.array([0.0, 0.0]), 10.0, 600.0, 700.0, safety_distance_mm=0.5)
    scene = dataclasses.replace(
        PAPER.scene, spheres=(), bone=bone, fragment=FragmentCylinder(11.0, 30.0)
    )
    z = 600.0 - gap_mm  # the fragment's end face (the reference point) below the bone's face
    start = Pose(np.array([-30.0, 0.0, z]), np.eye(3))
    goal = Pose(np.array([30.0, 0.0, z]), np.eye(3))
    problem = PlanningProblem(scene, start, goal)
    traj, dp, dr = _straight_motion(problem, start, goal)
    cert = certify_trajectory(problem, traj, dp, dr, LIMITS)  # type: ignore[arg-type]
    bone_c = cert.condition("bone_clearance")
    # the exact figure is gap - 0.5; the FK motion wobbles by a few hundredths of a mm
    exact = gap_mm - 0.5 + CONTACT_TOLERANCE_MM
    assert exact - 0.03 <= bone_c.worst_margin <= exact + 1e-6
    assert cert.passed is certified, cert.failed
    if not certified:
        assert cert.failed == ("bone_clearance",)
        assert bone_c.detail.startswith("fragment vs bone")


def test_safety_distances_are_offsets_of_fragment_and_bone() -> None:
    from planning.scene import Sphere

    scene = Scene(
        workspace=PAPER.scene.workspace,
        spheres=(Sphere(np.array([0.0, 0.0, 540.0]), 5.0),),
        bone=BoneCylinder(np.array([0.0, 0.0]), 8.0, 610.0, 700.0, safety_distance_mm=0.7),
        fragment=FragmentCylinder(radius_mm=12.0, length_mm=30.0, safety_distance_mm=1.5),
    )
    m = state_margins(scene, np.array([[0.0, 0.0, 600.0]]), np.eye(3)[None])
    # sphere 30 - 5 below the fragment end, fragment offset 1.5
    assert m["obstacle_clearance"][0] == pytest.approx(25.0 - 1.5)
    # bone face 10 mm above the fragment face: minus both offsets (the point: minus the bone's)
    assert m["bone_clearance"][0] == pytest.approx(10.0 - 0.7 - 1.5 + CONTACT_TOLERANCE_MM)


def test_bone_margin_tapers_near_the_dock_points() -> None:
    bone = BoneCylinder(np.array([0.0, 0.0]), 11.0, 610.0, 700.0, safety_distance_mm=0.5)
    scene = Scene(workspace=PAPER.scene.workspace, bone=bone, fragment=FRAGMENT)
    goal = Pose(np.array([0.0, 0.0, 610.0]), np.eye(3))  # docked: end faces in contact
    start = Pose(np.array([0.0, 0.0, 590.0]), np.eye(3))
    problem = docking_problem(scene, start, goal)
    pos, rot = interpolate(start, goal, np.linspace(0.0, 1.0, 2001))
    m = state_margins(problem.scene, pos, rot)["bone_clearance"]
    assert m[-1] == pytest.approx(CONTACT_TOLERANCE_MM, abs=1e-9)  # contact at the dock point
    assert np.all(m >= 0.0)  # the straight approach keeps the tapered margin
    far = state_margins(problem.scene, np.array([[0.0, 0.0, 600.0]]), np.eye(3)[None])
    assert far["bone_clearance"][0] == pytest.approx(10.0 - 0.5 + CONTACT_TOLERANCE_MM)
    # without dock points the full offset is required at the contact: refused
    flat = state_margins(scene, pos[-1:], rot[-1:])["bone_clearance"]
    assert flat[0] == pytest.approx(-0.5 + CONTACT_TOLERANCE_MM)
    seq = pose_sequence_conditions(problem.scene, pos, rot, np.linspace(0, 1, 2001))
    assert {c.name: c for c in seq.conditions}["bone_clearance"].passed
    # the fragment's own offset does not taper (as in the planner's validity)
    padded = dataclasses.replace(
        problem.scene, fragment=dataclasses.replace(FRAGMENT, safety_distance_mm=0.3)
    )
    at_dock = state_margins(padded, pos[-1:], rot[-1:])["bone_clearance"]
    assert at_dock[0] == pytest.approx(-0.3 + CONTACT_TOLERANCE_MM, abs=1e-9)


# --------------------------------------------------------------------------------------
# rings (tori)
# --------------------------------------------------------------------------------------


def test_point_torus_distance_known_values() -> None:
    pts = np.array([[100.0, 0.0, 0.0], [110.0, 0.0, 0.0], [0.0, 0.0, 0.0], [100.0, 0.0, 8.0]])
    d = point_torus_distance_mm(pts, 100.0, 5.0)
    assert np.allclose(d, [-5.0, 5.0, 95.0, 3.0])


@settings(max_examples=15, deadline=None)
@given(
    centre=st.tuples(*[st.floats(-200.0, 200.0)] * 3),
    angles=st.tuples(*[st.floats(-180.0, 180.0)] * 3),
    radius=st.floats(20.0, 450.0),
)
def test_circle_clearance_bounds_the_dense_minimum(
    centre: tuple[float, float, float], angles: tuple[float, float, float], radius: float
) -> None:
    rot = Rotation.from_euler("ZYX", angles, degrees=True).as_matrix()

    def sdf(pts: FloatArray, lanes: object = None) -> FloatArray:
        return capped_cylinder_sdf_mm(pts, 12.0, -30.0, 30.0)

    c = np.array([centre])
    got = float(circle_solid_clearance_mm(sdf, c, rot[None, :, 0], rot[None, :, 1], radius)[0])
    phi = np.linspace(0.0, 2.0 * np.pi, 200_001)
    pts = c + radius * (np.cos(phi)[:, None] * rot[:, 0] + np.sin(phi)[:, None] * rot[:, 1])
    dense = float(np.min(sdf(pts[None]))[()])
    # never above the (dense) true minimum; within the coarse arc's slack in any case
    assert got <= dense + 1e-9
    assert got >= dense - np.pi * radius / CIRCLE_SAMPLES[0] - radius * 2 * np.pi / 200_000


def test_circle_clearance_is_tight_at_an_isolated_minimum() -> None:
    """A 450 mm ring passing 8 mm from a tilted cylinder: within the fine slack."""
    rot = Rotation.from_euler("X", 20.0, degrees=True).as_matrix()

    def sdf(pts: FloatArray, lanes: object = None) -> FloatArray:
        local = (pts - np.array([470.0, 0.0, 5.0])) @ rot
        return capped_cylinder_sdf_mm(local, 12.0, -30.0, 30.0)

    z = np.zeros((1, 3))
    got = float(circle_solid_clearance_mm(sdf, z, np.eye(3)[None, 0], np.eye(3)[None, 1], 450.0)[0])
    phi = np.linspace(-0.2, 0.2, 400_001)
    pts = 450.0 * np.stack([np.cos(phi), np.sin(phi), np.zeros_like(phi)], axis=1)
    dense = float(np.min(sdf(pts)))
    slack = circle_bound_slack_mm(450.0)
    assert slack < 0.011
    assert dense - slack - 1e-6 <= got <= dense + 1e-9


# --------------------------------------------------------------------------------------
# a tilted docking motion (issue 7, section 6): certified when it keeps the margin
# --------------------------------------------------------------------------------------


@pytest.mark.parametrize(("z0_mm", "certified"), [(605.0, True), (607.0, False)])
def test_a_tilted_docking_motion_certifies_when_it_keeps_the_tapered_margin(
    z0_mm: float, certified: bool
) -> None:
    """Dock from 8 deg varus and 20 deg rotation onto the bone's end face, 0.5 mm offset.

    The last steps of an approach into contact shrink the margin as fast as the step,
    so the between-samples bound alone cannot prove them; the certificate re-samples
    those intervals. Starting 5 mm below the face the motion keeps the tapered margin
    everywhere and certifies; from 3 mm the tilted rim cuts into it (about -0.014 mm
    on the path itself) and it is refused.
    """
    bone = BoneCylinder(np.array([0.0, 0.0]), 11.0, 610.0, 700.0, safety_distance_mm=0.5)
    scene = dataclasses.replace(PAPER.scene, spheres=(), bone=bone, fragment=FRAGMENT)
    start = Pose(np.array([0.0, 0.0, z0_mm]), TILT)
    goal = Pose(np.array([0.0, 0.0, 610.0]), np.eye(3))
    problem = docking_problem(scene, start, goal)
    traj, dp, dr = _straight_motion(problem, start, goal)
    on_path = state_margins(problem.scene, dp, dr)["bone_clearance"]
    cert = certify_trajectory(problem, traj, dp, dr, LIMITS)  # type: ignore[arg-type]
    assert cert.passed is certified, cert.failed
    assert (float(on_path.min()) >= 0.0) is certified  # the verdict is the path's
    if certified:
        assert cert.n_refined_samples > 0  # proven by re-sampling near the contact
    else:
        assert cert.failed == ("bone_clearance",)
        assert cert.condition("bone_clearance").worst_margin < -0.01


def test_moving_ring_against_the_bone_is_tight_near_and_bounded_far() -> None:
    rings = dataclasses.replace(
        PAPER.scene.geometry,
        base_ring_radius_mm=450.0,
        platform_ring_radius_mm=150.0,
        ring_tube_radius_mm=8.0,
    )
    bone = dataclasses.replace(BONE, safety_distance_mm=0.5)
    scene = Scene(workspace=PAPER.scene.workspace, geometry=rings, bone=bone, fragment=FRAGMENT)
    # ring centre 130 mm off the bone axis, in a plane crossing the bone: the ring's
    # nearest centre-line point is 20 mm from the axis -> 20 - 11 - 8 - 0.5 = 0.5 mm
    near = state_margins(scene, np.array([[130.0, 0.0, 650.0]]), np.eye(3)[None])
    assert 0.5 - circle_bound_slack_mm(150.0) - 1e-9 <= near["ring_clearance"][0] <= 0.5 + 1e-9
    # coaxial: 150 - 11 - 8 - 0.5 everywhere along the ring; far, so the coarse bound
    far = state_margins(scene, np.array([[0.0, 0.0, 650.0]]), np.eye(3)[None])
    exact = 150.0 - 11.0 - 8.0 - 0.5
    assert exact - circle_bound_slack_mm(150.0, level=0) - 1e-9 <= far["ring_clearance"][0]
    assert far["ring_clearance"][0] <= exact + 1e-9


def test_a_nearly_coaxial_fragment_below_the_face_is_not_reported_farther() -> None:
    """Regression: a fragment tilted 0.4 deg under the bone's end face. The support
    point for a direction nearly along its axis used to leave the rim plane, and the
    dual value built from it put the clearance at 0.926 mm for a true 0.870 mm."""
    a0 = np.array([[0.0, 0.0, 599.0595981296638]])
    a1 = np.array([[0.0, 0.42439781235679175, 539.0610990942973]])
    b0, b1 = np.array([[0.0, 0.0, 600.0]]), np.array([[0.0, 0.0, 700.0]])
    u = (a1 - a0)[0] / np.linalg.norm(a1 - a0)
    # the top rim's highest point: r sin(tilt) above the face centre
    exact = 600.0 - (a0[0, 2] + 10.0 * np.sqrt(1.0 - u[2] ** 2))
    got = float(convex_clearance_mm(a0, a1, 10.0, b0, b1, 12.0)[0])
    assert exact == pytest.approx(0.8696689016, abs=1e-9)
    assert exact - 1e-6 <= got <= exact + 1e-9


@settings(max_examples=60, deadline=None)
@given(
    tilt_deg=st.floats(1e-7, 3.0),
    azimuth_deg=st.floats(0.0, 360.0),
    gap_mm=st.floats(0.001, 3.0),
    radius=st.floats(5.0, 11.0),
)
def test_nearly_vertical_fragments_below_the_face_never_overstate(
    tilt_deg: float, azimuth_deg: float, gap_mm: float, radius: float
) -> None:
    """Closed form: a fragment (radius < the bone's 12 mm) on the bone axis below its
    end face, tilted ``t``: its highest point is the top rim's, ``r sin t`` above the
    top-face centre, and the distance is the gap from there to the face."""
    t, az = np.deg2rad(tilt_deg), np.deg2rad(azimuth_deg)
    u = np.array([np.sin(t) * np.cos(az), np.sin(t) * np.sin(az), -np.cos(t)])
    top = np.array([0.0, 0.0, 600.0 - gap_mm - radius * np.sin(t)])
    a0, a1 = top[None], (top + 60.0 * u)[None]
    b0, b1 = np.array([[0.0, 0.0, 600.0]]), np.array([[0.0, 0.0, 700.0]])
    got = float(convex_clearance_mm(a0, a1, radius, b0, b1, 12.0)[0])
    assert gap_mm - 1e-6 <= got <= gap_mm + 1e-9
