"""The certificate: independent clearance kernels, the paper case, and named rejections."""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from motion_paths import detour, paper_problem
from scipy.spatial.transform import Rotation

from planning.certify import (
    CONTACT_TOLERANCE_MM,
    CertificateLimits,
    capped_cylinder_sdf_mm,
    certify_trajectory,
    scene_state_margins,
    segment_distance_mm,
    state_margins,
)
from planning.pose import Pose
from planning.robot import HexapodGeometry
from planning.scene import BoneCylinder, Box, FragmentCylinder, PlanningProblem, Sphere
from planning.smoothing import smooth_path
from planning.trajectory import FitKind, RodTrajectory, fit_trajectory
from planning.units import FloatArray

PROBLEM = paper_problem()
LIMITS = CertificateLimits(v_max_mm_s=2.0, a_max_mm_s2=1.0)


@pytest.fixture(scope="module")
def paper_motion() -> tuple[RodTrajectory, RodTrajectory, FloatArray, FloatArray]:
    pts, rots = detour(PROBLEM, 9.5)
    res = smooth_path(PROBLEM.start, PROBLEM.goal, pts, rots, scene_state_margins(PROBLEM.scene))
    d = res.path.dense(0.1)
    u, pos, rot = res.path.at_arc_length(np.linspace(0.0, 1.0, 165))
    s = np.interp(u, d.u, d.s_pose_mm)
    from planning.robot import rod_lengths_mm

    lengths = rod_lengths_mm(PROBLEM.scene.geometry, pos, rot)
    piecewise = fit_trajectory(s, lengths, kind=FitKind.PIECEWISE)
    single = fit_trajectory(s, lengths, kind=FitKind.SINGLE)
    desired = res.path.dense(0.02)
    return piecewise, single, desired.positions_mm, desired.rotations


# --------------------------------------------------------------------------------------
# kernels from first principles
# --------------------------------------------------------------------------------------


def test_capped_cylinder_signed_distance_known_values() -> None:
    pts = np.array(
        [
            [0.0, 0.0, 5.0],  # inside, 5 from either cap, 10 from the side: depth 5
            [13.0, 0.0, 5.0],  # 3 beyond the side
            [0.0, 0.0, 14.0],  # 4 above the top cap
            [13.0, 0.0, 14.0],  # beyond the rim: hypot(3, 4)
            [10.0, 0.0, 5.0],  # on the side surface
        ]
    )
    sdf = capped_cylinder_sdf_mm(pts, 10.0, 0.0, 10.0)
    assert np.allclose(sdf, [-5.0, 3.0, 4.0, 5.0, 0.0])


seg = st.tuples(*[st.floats(-50, 50)] * 3).map(np.array)


@settings(max_examples=150)
@given(p1=seg, q1=seg, p2=seg, q2=seg)
def test_segment_distance_is_the_minimum_over_both_segments(
    p1: FloatArray, q1: FloatArray, p2: FloatArray, q2: FloatArray
) -> None:
    if min(np.linalg.norm(q1 - p1), np.linalg.norm(q2 - p2)) < 1e-3:
        return
    d = float(segment_distance_mm(p1, q1, p2, q2))
    s = np.linspace(0, 1, 401)
    a = p1 + s[:, None] * (q1 - p1)
    b = p2 + s[:, None] * (q2 - p2)
    brute = np.min(np.linalg.norm(a[:, None] - b[None], axis=-1))
    step = max(np.linalg.norm(q1 - p1), np.linalg.norm(q2 - p2)) / 400
    assert d <= brute + 1e-9
    assert d >= brute - step


def test_parallel_segments() -> None:
    d = segment_distance_mm(
        np.array([0.0, 0, 0]), np.array([10.0, 0, 0]), np.array([5.0, 3, 0]), np.array([20.0, 3, 0])
    )
    assert float(d) == pytest.approx(3.0)


def test_state_margins_cover_bone_fragment_and_workspace() -> None:
    scene = dataclasses.replace(
        PROBLEM.scene,
        spheres=(Sphere(np.array([0.0, 0.0, 540.0]), 5.0),),
        bone=BoneCylinder(np.array([0.0, 0.0]), 8.0, 610.0, 700.0),
        fragment=FragmentCylinder(radius_mm=12.0, length_mm=30.0),
    )
    # platform at z = 600, identity: fragment occupies z in [570, 600], radius 12;
    # sphere at z = 540 -> 30 - 5 = 25 mm below the fragment end; bone 10 mm above
    m = state_margins(scene, np.array([[0.0, 0.0, 600.0]]), np.eye(3)[None])
    assert m["obstacle_clearance"][0] == pytest.approx(25.0)
    assert m["bone_clearance"][0] == pytest.approx(10.0 + CONTACT_TOLERANCE_MM)
    # the solid fragment (radius 12) reaches the bone sideways before its point does
    m = state_margins(scene, np.array([[25.0, 0.0, 620.0]]), np.eye(3)[None])
    assert m["bone_clearance"][0] == pytest.approx(25.0 - 12.0 - 8.0 + CONTACT_TOLERANCE_MM)
    # tilted fragment overlapping the bone: the lower bound reports a penetration
    tilt = Rotation.from_euler("y", 60.0, degrees=True).as_matrix()
    m = state_margins(scene, np.array([[0.0, 0.0, 605.0]]), tilt[None])
    assert m["bone_clearance"][0] < 0.0
    # docking: end faces in contact count as clear (within the contact tolerance)
    m = state_margins(scene, np.array([[0.0, 0.0, 610.0]]), np.eye(3)[None])
    assert 0.0 <= m["bone_clearance"][0] <= 2 * CONTACT_TOLERANCE_MM
    scene_near = dataclasses.replace(scene, bone=None)
    m = state_margins(scene_near, np.array([[0.0, 0.0, 600.0]]), np.eye(3)[None])
    assert m["obstacle_clearance"][0] == pytest.approx(25.0)
    m = state_margins(scene_near, np.array([[44.0, 0.0, 600.0]]), np.eye(3)[None])
    assert m["workspace"][0] == pytest.approx(1.0)


# --------------------------------------------------------------------------------------
# paper case
# --------------------------------------------------------------------------------------


def test_paper_case_piecewise_fit_certifies(paper_motion) -> None:  # type: ignore[no-untyped-def]
    piecewise, _, dp, dr = paper_motion
    cert = certify_trajectory(PROBLEM, piecewise, dp, dr, LIMITS)
    assert cert.passed, cert.failed
    assert cert.fk_max_deviation_mm <= 0.05
    assert cert.fk_max_deviation_deg <= 0.05
    assert cert.condition("end_velocity").worst_margin >= 0.0  # |v| <= 1e-9 at both ends
    assert cert.condition("end_acceleration").worst_margin >= 0.0
    assert cert.condition("obstacle_clearance").worst_margin == pytest.approx(1.60, abs=0.02)
    assert cert.condition("rod_velocity").worst_margin >= 0.0
    assert cert.condition("rod_acceleration").worst_margin == pytest.approx(0.0, abs=1e-3)
    assert cert.n_samples >= 2001 and cert.max_point_step_mm < 0.05


def test_paper_case_single_polynomial_is_reported_and_rejected(paper_motion) -> None:  # type: ignore[no-untyped-def]
    piecewise, single, dp, dr = paper_motion
    cert = certify_trajectory(PROBLEM, single, dp, dr, LIMITS)
    ref = certify_trajectory(PROBLEM, piecewise, dp, dr, LIMITS)
    assert cert.fk_max_deviation_mm > 10 * ref.fk_max_deviation_mm
    assert 0.2 < cert.fk_max_deviation_mm < 1.0  # golden: ~0.47 mm
    assert "fk_position_deviation" in cert.failed
    assert cert.condition("end_velocity").passed  # the boundary conditions still hold


# --------------------------------------------------------------------------------------
# rejections name the broken condition
# --------------------------------------------------------------------------------------


@dataclass(frozen=True)
class _Perturbed:
    """A trajectory wrapper: time-compressed and/or with a smooth bump on one rod."""

    base: RodTrajectory
    speed_up: float = 1.0
    bump_mm: float = 0.0
    rod: int = 0

    @property
    def duration_s(self) -> float:
        return self.base.duration_s / self.speed_up

    def evaluate(self, t_s: object, derivative: int = 0) -> FloatArray:
        t = np.atleast_1d(np.asarray(t_s, dtype=float))
        out = self.base.evaluate(t * self.speed_up, derivative) * self.speed_up**derivative
        if self.bump_mm:
            x = np.clip(t / self.duration_s, 0, 1)
            w = np.pi / self.duration_s
            bump = [
                np.sin(np.pi * x) ** 4,
                4 * np.sin(np.pi * x) ** 3 * np.cos(np.pi * x) * w,
                (12 * np.sin(np.pi * x) ** 2 * np.cos(np.pi * x) ** 2 - 4 * np.sin(np.pi * x) ** 4)
                * w**2,
            ][derivative]
            out[:, self.rod] += self.bump_mm * bump
        return out


def _scene(**changes: object) -> PlanningProblem:
    return dataclasses.replace(PROBLEM, scene=dataclasses.replace(PROBLEM.scene, **changes))


def _geometry(**changes: object) -> HexapodGeometry:
    return dataclasses.replace(PROBLEM.scene.geometry, **changes)


_ON_PATH = [np.zeros(3)]
CASES = {
    "rod_velocity": lambda tr: (PROBLEM, tr, dataclasses.replace(LIMITS, v_max_mm_s=1.5)),
    "rod_acceleration": lambda tr: (PROBLEM, tr, dataclasses.replace(LIMITS, a_max_mm_s2=0.5)),
    "condition_number": lambda tr: (
        PROBLEM,
        tr,
        dataclasses.replace(LIMITS, condition_number_max=3.5),
    ),
    "rod_length": lambda tr: (_scene(geometry=_geometry(rod_length_max_mm=700.0)), tr, LIMITS),
    "hinge_angle": lambda tr: (
        _scene(geometry=_geometry(hinge_max_rad=np.deg2rad(45.0))),
        tr,
        LIMITS,
    ),
    "rod_rod_gap": lambda tr: (_scene(geometry=_geometry(rod_diameter_mm=60.0)), tr, LIMITS),
    "workspace": lambda tr: (
        _scene(workspace=Box(np.array([-35.0, -35.0, 540.0]), np.array([45.0, 45.0, 590.0]))),
        tr,
        LIMITS,
    ),
    # a small extra keep-out sphere on the path at two thirds of the way
    "obstacle_clearance": lambda tr: (
        _scene(
            spheres=(
                *PROBLEM.scene.spheres,
                Sphere(_ON_PATH[0], 0.5),
            )
        ),
        tr,
        LIMITS,
    ),
    "fk_position_deviation": lambda tr: (
        PROBLEM,
        _Perturbed(tr, bump_mm=0.5, rod=2),
        dataclasses.replace(LIMITS, v_max_mm_s=50.0, a_max_mm_s2=50.0),
    ),
}


@pytest.mark.parametrize("name", sorted(CASES))
def test_a_broken_condition_is_named(name: str, paper_motion) -> None:  # type: ignore[no-untyped-def]
    piecewise, _, dp, dr = paper_motion
    _ON_PATH[0] = dp[2 * len(dp) // 3]
    problem, traj, limits = CASES[name](piecewise)
    cert = certify_trajectory(problem, traj, dp, dr, limits)
    assert not cert.passed
    assert name in cert.failed
    c = cert.condition(name)
    assert c.worst_margin < 0 and 0.0 <= c.at_t_s <= traj.duration_s


@settings(max_examples=12)
@given(speed_up=st.floats(1.05, 3.0))
def test_a_faster_trajectory_is_rejected_for_velocity(speed_up: float, paper_motion) -> None:  # type: ignore[no-untyped-def]
    piecewise, _, dp, dr = paper_motion
    cert = certify_trajectory(PROBLEM, _Perturbed(piecewise, speed_up=speed_up), dp, dr, LIMITS)
    assert "rod_velocity" in cert.failed
    worst = cert.condition("rod_velocity")
    expected = 2.0 - speed_up * float(np.max(piecewise.max_abs_velocity_mm_s))
    assert worst.worst_margin == pytest.approx(expected, abs=2e-3)
    # faster by s^2 in acceleration, so that one breaks too
    assert "rod_acceleration" in cert.failed


@settings(max_examples=12)
@given(bump=st.floats(0.2, 3.0), rod=st.integers(0, 5))
def test_a_bent_trajectory_is_rejected_for_deviation(bump: float, rod: int, paper_motion) -> None:  # type: ignore[no-untyped-def]
    piecewise, _, dp, dr = paper_motion
    loose = dataclasses.replace(LIMITS, v_max_mm_s=50.0, a_max_mm_s2=50.0)
    cert = certify_trajectory(PROBLEM, _Perturbed(piecewise, bump_mm=bump, rod=rod), dp, dr, loose)
    assert "fk_position_deviation" in cert.failed or "fk_rotation_deviation" in cert.failed
    assert cert.condition("endpoint_position").passed  # the bump vanishes at both ends


def test_end_velocity_must_be_zero(paper_motion) -> None:  # type: ignore[no-untyped-def]
    piecewise, _, dp, dr = paper_motion

    @dataclass(frozen=True)
    class Linear:
        duration_s: float

        def evaluate(self, t_s: object, derivative: int = 0) -> FloatArray:
            t = np.atleast_1d(np.asarray(t_s, dtype=float))[:, None]
            l0 = piecewise.sample_lengths_mm[0]
            lf = piecewise.sample_lengths_mm[-1]
            if derivative == 0:
                return l0 + (lf - l0) * t / self.duration_s
            if derivative == 1:
                return np.broadcast_to((lf - l0) / self.duration_s, (len(t), 6)).copy()
            return np.zeros((len(t), 6))

    cert = certify_trajectory(PROBLEM, Linear(200.0), dp, dr, LIMITS)
    assert "end_velocity" in cert.failed
    assert cert.condition("end_velocity").at_t_s in (0.0, 200.0)


def test_limits_are_validated() -> None:
    from planning.errors import InvalidInputError

    with pytest.raises(InvalidInputError):
        CertificateLimits(v_max_mm_s=0.0, a_max_mm_s2=1.0)
    with pytest.raises(InvalidInputError):
        CertificateLimits(v_max_mm_s=1.0, a_max_mm_s2=1.0, condition_number_max=0.5)
    _ = Pose  # keep the import for readers: poses are base_R_platform + mm


def test_a_keep_out_sphere_between_two_samples_is_caught(paper_motion) -> None:  # type: ignore[no-untyped-def]
    """The certificate's claim holds between its samples, not only at them."""
    piecewise, _, d_pos, d_rot = paper_motion
    limits = LIMITS
    cert = certify_trajectory(PROBLEM, piecewise, d_pos, d_rot, limits)
    assert cert.passed
    t = cert.fk_times_s
    k = len(t) // 3
    p = cert.fk_positions_mm
    mid = 0.5 * (p[k] + p[k + 1])
    radius = 0.45 * float(np.linalg.norm(p[k + 1] - p[k]))  # misses both samples
    assert np.linalg.norm(p[k] - mid) > radius and np.linalg.norm(p[k + 1] - mid) > radius
    scene = dataclasses.replace(
        PROBLEM.scene, spheres=(*PROBLEM.scene.spheres, Sphere(mid, radius, "between"))
    )
    problem = dataclasses.replace(PROBLEM, scene=scene)
    cert = certify_trajectory(problem, piecewise, d_pos, d_rot, limits)
    assert not cert.passed
    assert cert.failed == ("obstacle_clearance",)
    worst = cert.condition("obstacle_clearance")
    assert worst.worst_margin < 0.0 and "between samples" in worst.detail
    assert t[k] <= worst.at_t_s <= t[k + 1]


def test_exact_velocity_maximum_is_used_when_the_trajectory_gives_it(paper_motion) -> None:  # type: ignore[no-untyped-def]
    piecewise, _, d_pos, d_rot = paper_motion
    peak = float(np.max(piecewise.max_abs_velocity_mm_s))
    # a limit just below the exact peak: the samples alone might miss it, the maxima do not
    limits = CertificateLimits(v_max_mm_s=peak * (1 - 1e-9), a_max_mm_s2=LIMITS.a_max_mm_s2)
    cert = certify_trajectory(PROBLEM, piecewise, d_pos, d_rot, limits)
    assert "rod_velocity" in cert.failed


# --------------------------------------------------------------------------------------
# the whole robot: rods and rings against the obstacles
# --------------------------------------------------------------------------------------


def _rod_point(cert, rod: int, k: int, from_fragment_mm: float) -> FloatArray:  # type: ignore[no-untyped-def]
    """The point of ``rod`` (0-based) at FK sample ``k`` that lies ``from_fragment_mm`` from p."""
    g = PROBLEM.scene.geometry
    p = cert.fk_positions_mm[k]
    tip = p + cert.fk_rotations[k] @ g.platform_joints_mm[rod]
    base = g.base_joints_mm[rod]
    s = np.linspace(0.0, 1.0, 100_001)
    pts = tip + s[:, None] * (base - tip)
    i = int(np.argmin(np.abs(np.linalg.norm(pts - p, axis=1) - from_fragment_mm)))
    return np.asarray(pts[i], dtype=float)


def test_a_sphere_on_rod_1_is_refused_naming_the_rod(paper_motion) -> None:  # type: ignore[no-untyped-def]
    """Issue 7 section 2: a 15 mm keep-out sphere on rod 1, about 290 mm from the fragment."""
    piecewise, _, dp, dr = paper_motion
    clear = certify_trajectory(PROBLEM, piecewise, dp, dr, LIMITS)
    assert clear.passed
    assert clear.condition("rod_obstacle_clearance").worst_margin > 100.0
    k = clear.n_samples // 2
    centre = _rod_point(clear, 0, k, 290.0)
    problem = _scene(spheres=(*PROBLEM.scene.spheres, Sphere(centre, 15.0, "on rod 1")))
    cert = certify_trajectory(problem, piecewise, dp, dr, LIMITS)
    assert cert.failed == ("rod_obstacle_clearance",)  # the fragment itself is far from it
    c = cert.condition("rod_obstacle_clearance")
    assert c.detail.startswith("rod 1 vs sphere 2 'on rod 1'")
    # the sphere's centre is on the rod's axis: depth = sphere radius + rod radius
    assert c.worst_margin == pytest.approx(-15.0 - 10.0, abs=0.05)
    assert cert.condition("obstacle_clearance").passed


def test_a_sphere_hit_by_a_rod_between_two_samples_is_caught() -> None:
    """Rod points move at most as far as their platform joint: the rate bound holds."""
    from planning.certify import pose_sequence_conditions
    from planning.robot import inverse_kinematics

    g = PROBLEM.scene.geometry
    p = np.array([[-40.0, 0.0, 580.0], [0.0, 0.0, 580.0], [40.0, 0.0, 580.0]])
    rot = np.broadcast_to(np.eye(3), (3, 3, 3))
    ik = inverse_kinematics(g, p, rot)
    mid = g.base_joints_mm[0] + 0.5 * ik.rod_unit[1, 0] * ik.rod_lengths_mm[1, 0]
    scene = dataclasses.replace(PROBLEM.scene, spheres=(Sphere(mid, 2.0, "between"),))
    sampled = state_margins(scene, p, rot)["rod_obstacle_clearance"]
    assert sampled[1] == pytest.approx(-12.0, abs=1e-6)  # the middle pose hits it
    ends = pose_sequence_conditions(scene, p[[0, 2]], rot[[0, 2]], np.array([0.0, 2.0]))
    rods = {c.name: c for c in ends.conditions}["rod_obstacle_clearance"]
    assert sampled[0] > 0.0 and sampled[2] > 0.0  # ... the two end samples miss it
    assert not rods.passed and rods.detail == "rod 1 vs sphere 1 'between', between samples"
    assert list(ends.unproven_intervals) == [0]  # a caller may re-sample that interval


def test_rings_count_when_modelled(paper_motion) -> None:  # type: ignore[no-untyped-def]
    piecewise, _, dp, dr = paper_motion
    rings = _geometry(
        base_ring_radius_mm=450.0, platform_ring_radius_mm=150.0, ring_tube_radius_mm=8.0
    )
    problem = _scene(geometry=rings)
    cert = certify_trajectory(problem, piecewise, dp, dr, LIMITS)
    assert cert.passed, cert.failed
    ring = cert.condition("ring_clearance")
    assert 100.0 < ring.worst_margin < np.inf  # the keep-out sphere is far from both rings
    # not modelled: nothing to check
    assert certify_trajectory(PROBLEM, piecewise, dp, dr, LIMITS).condition(
        "ring_clearance"
    ).worst_margin == float("inf")
    # a sphere on the moving ring (between the joints at 70 and 170 deg) is refused
    k = cert.n_samples // 2
    phi = np.deg2rad(120.0)
    on_ring = cert.fk_positions_mm[k] + cert.fk_rotations[k] @ np.array(
        [150.0 * np.cos(phi), 150.0 * np.sin(phi), 0.0]
    )
    bad = _scene(geometry=rings, spheres=(*PROBLEM.scene.spheres, Sphere(on_ring, 4.0, "cuff")))
    cert = certify_trajectory(bad, piecewise, dp, dr, LIMITS)
    assert "ring_clearance" in cert.failed
    c = cert.condition("ring_clearance")
    assert c.detail.startswith("moving ring vs sphere 2 'cuff'")
    assert c.worst_margin == pytest.approx(-12.0, abs=0.05)


@pytest.mark.filterwarnings("ignore:All-NaN slice:RuntimeWarning")
@settings(max_examples=25, deadline=None)
@given(
    seed=st.integers(0, 2**32 - 1),
    lengths=st.lists(st.integers(1, 9), min_size=1, max_size=6),
    docked=st.booleans(),
)
def test_batched_sequences_equal_one_call_each(seed: int, lengths: list[int], docked: bool) -> None:
    """:func:`pose_sequences_conditions` gives every motion the result of its own
    :func:`pose_sequence_conditions` call, to the last bit (the fixator's order search
    checks a session's 192 moves in one batch): every condition's verdict, worst margin,
    time and detail, the largest step and the unproven intervals; a NaN sample (failed
    FK) and a sample flagged invalid stay in their own motion."""
    from planning.certify import pose_sequence_conditions, pose_sequences_conditions

    rng = np.random.default_rng(seed)
    scene = dataclasses.replace(
        PROBLEM.scene,
        spheres=(Sphere(np.array([4.0, 3.0, 575.0]), 6.0, "nerve"),),
        bone=BoneCylinder(np.array([0.0, 0.0]), 9.0, 601.0, 700.0),
        fragment=FragmentCylinder(radius_mm=9.0, length_mm=30.0),
        dock_points_mm=(np.array([0.0, 0.0, 600.0]),) if docked else (),
    )
    n = sum(lengths)
    p = np.array([0.0, 0.0, 590.0]) + rng.normal(0.0, 6.0, (n, 3))
    rot = Rotation.from_rotvec(rng.normal(0.0, 0.1, (n, 3))).as_matrix()
    t = rng.random(n).cumsum()
    valid = rng.random(n) > 0.1
    p[rng.integers(n)] = np.nan
    starts = np.cumsum([0, *lengths[:-1]])
    batched = pose_sequences_conditions(scene, p, rot, t, starts, 10.0, valid)
    assert len(batched) == len(lengths)
    for a, k, got in zip(starts, lengths, batched, strict=True):
        sl = slice(a, a + k)
        one = pose_sequence_conditions(scene, p[sl], rot[sl], t[sl], 10.0, valid[sl])
        assert got.conditions == one.conditions
        assert got.max_point_step_mm == one.max_point_step_mm or (
            np.isnan(got.max_point_step_mm) and np.isnan(one.max_point_step_mm)
        )
        assert np.array_equal(got.unproven_intervals, one.unproven_intervals)


def test_batched_sequences_refuse_bad_starts() -> None:
    from planning.certify import pose_sequences_conditions
    from planning.errors import InvalidInputError

    p = np.zeros((4, 3)) + np.array([0.0, 0.0, 600.0])
    rot = np.broadcast_to(np.eye(3), (4, 3, 3))
    for starts in ([1, 2], [0, 2, 2], [0, 4]):
        with pytest.raises(InvalidInputError):
            pose_sequences_conditions(PROBLEM.scene, p, rot, np.arange(4.0), starts)
