"""Kinematics of the 6-UPU hexapod: IK, FK (Newton), hinges, limits, Jacobian."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
from hypothesis import assume, given
from hypothesis import strategies as st

from planning.errors import InvalidInputError
from planning.pose import Pose, matrix_from_euler_deg, rotation_angle_rad
from planning.robot import (
    HexapodGeometry,
    LimitKind,
    condition_number,
    default_geometry,
    feasibility_reports,
    feasible_mask,
    forward_kinematics,
    forward_kinematics_path,
    inverse_kinematics,
    jacobian,
    limit_violations,
    pose_report,
    rod_lengths_mm,
)

GOLDEN = json.loads((Path(__file__).parents[1] / "golden" / "paper_kinematics.json").read_text())
GEOM = default_geometry()
LOW = np.array([-35.0, -35.0, 540.0])
HIGH = np.array([45.0, 45.0, 620.0])

positions = st.tuples(
    st.floats(LOW[0], HIGH[0]), st.floats(LOW[1], HIGH[1]), st.floats(LOW[2], HIGH[2])
)
eulers = st.tuples(st.floats(-20, 20), st.floats(-20, 20), st.floats(-20, 20))


@given(positions, eulers)
def test_fk_of_ik_returns_the_pose(p: tuple[float, ...], e: tuple[float, ...]) -> None:
    rot = matrix_from_euler_deg(e)
    ik = inverse_kinematics(GEOM, p, rot)
    # the property is about feasible poses: a box corner at 20 deg about all three axes
    # (e.g. (11, 0, 540) mm, (20, 20, 20) deg: rod 1 at 568.8 mm) lies outside the robot
    assume(bool(feasible_mask(GEOM, ik)[0]))
    fk = forward_kinematics(GEOM, ik.rod_lengths_mm, [0.0, 0.0, 600.0])
    assert fk.all_converged
    assert np.max(np.abs(fk.position_mm[0] - np.asarray(p))) <= 1e-9
    assert rotation_angle_rad(fk.rotation[0], rot) <= 1e-9


def test_fk_batched_matches_pose_by_pose() -> None:
    rng = np.random.default_rng(7)
    p = rng.uniform(LOW, HIGH, (50, 3))
    rot = matrix_from_euler_deg(rng.uniform(-15, 15, (50, 3)))
    lengths = rod_lengths_mm(GEOM, p, rot)
    fk = forward_kinematics(GEOM, lengths, [0.0, 0.0, 600.0])
    assert fk.all_converged
    np.testing.assert_allclose(fk.position_mm, p, atol=1e-9)
    assert np.max(fk.iterations) <= 10


def test_fk_reports_non_convergence_instead_of_garbage() -> None:
    # Rods all 569 mm on the default robot cannot be reached from far away in 2 iterations.
    fk = forward_kinematics(GEOM, np.full(6, 700.0), [200.0, 0.0, 300.0], max_iterations=2)
    assert not fk.all_converged
    assert fk.iterations[0] == 2
    assert fk.residual_mm[0] > 1e-3


def test_fk_path_warm_start_needs_few_iterations() -> None:
    t = np.linspace(0.0, 1.0, 2000)
    p = np.stack([20 * np.sin(3 * t), 15 * np.cos(2 * t) - 15, 560 + 40 * t], axis=1)
    rot = matrix_from_euler_deg(np.stack([12 * (1 - t), 15 * np.cos(4 * t), 10 * (1 - t)], axis=1))
    lengths = rod_lengths_mm(GEOM, p, rot)
    fk = forward_kinematics_path(GEOM, lengths, p[0], rot[0])
    assert fk.all_converged
    np.testing.assert_allclose(fk.position_mm, p, atol=1e-9)
    assert np.median(fk.iterations) <= 5


@pytest.mark.parametrize("key", ["start", "goal"])
def test_golden_rod_lengths_at_paper_poses(key: str) -> None:
    g = GOLDEN[key]
    report = pose_report(GEOM, Pose.from_euler_deg(g["position_mm"], g["euler_deg"]))
    np.testing.assert_allclose(report.rod_lengths_mm, g["rod_lengths_mm"], atol=1e-6)
    assert report.feasible
    # the paper reports rods of about 610-700 mm along its path
    assert report.rod_lengths_mm.min() >= 600.0 and report.rod_lengths_mm.max() <= 710.0


def test_goal_rods_by_law_of_cosines() -> None:
    expected = np.sqrt(450**2 + 150**2 - 2 * 450 * 150 * np.cos(np.deg2rad(38.0)) + 600**2)
    lengths = rod_lengths_mm(GEOM, [0.0, 0.0, 600.0], np.eye(3))
    np.testing.assert_allclose(lengths[0], expected, rtol=1e-14)
    hinge = np.rad2deg(np.arctan2(np.sqrt(expected**2 - 600**2), 600.0))
    ik = inverse_kinematics(GEOM, [0.0, 0.0, 600.0], np.eye(3))
    np.testing.assert_allclose(ik.hinge_deg[0], hinge, atol=1e-9)
    assert hinge == pytest.approx(GOLDEN["goal"]["hinge_deg_each"], abs=1e-3)


def _vertical_geometry() -> HexapodGeometry:
    """Every rod vertical: platform joint straight above its base joint."""
    ang = np.deg2rad(np.arange(6) * 60.0)
    ring = np.stack([200 * np.cos(ang), 200 * np.sin(ang), np.zeros(6)], axis=1)
    return HexapodGeometry(base_joints_mm=ring, platform_joints_mm=ring)


@pytest.mark.parametrize("z", [569.0, 800.0])
def test_limits_are_inclusive(z: float) -> None:
    g = _vertical_geometry()
    report = pose_report(g, Pose(np.array([0.0, 0.0, z])))
    np.testing.assert_array_equal(report.rod_lengths_mm, np.full(6, z))
    assert report.feasible, report.violations


def test_812_mm_rod_reported_with_index_value_and_limit() -> None:
    report = pose_report(_vertical_geometry(), Pose(np.array([0.0, 0.0, 812.0])))
    assert not report.feasible
    assert [v.rod for v in report.violations] == [1, 2, 3, 4, 5, 6]
    v = report.violations[2]
    assert v.kind is LimitKind.ROD_TOO_LONG
    assert v.value == pytest.approx(812.0) and v.limit == 800.0
    assert v.excess == pytest.approx(12.0)
    assert v.message("the start pose") == (
        "rod 3 length 812.0 mm exceeds the 800 mm maximum at the start pose"
    )


def test_short_rod_and_72_degree_hinge_reported() -> None:
    ang = np.deg2rad(np.arange(6) * 60.0)
    base = np.stack([200 * np.cos(ang), 200 * np.sin(ang), np.zeros(6)], axis=1)
    h = 200.0
    platform = base + np.array([h * np.tan(np.deg2rad(72.0)), 0.0, 0.0])
    g = HexapodGeometry(base_joints_mm=base, platform_joints_mm=platform, rod_length_min_mm=569.0)
    report = pose_report(g, Pose(np.array([0.0, 0.0, h])))
    kinds = {(v.kind, v.rod) for v in report.violations}
    for rod in range(1, 7):
        assert (LimitKind.BASE_HINGE, rod) in kinds
        assert (LimitKind.PLATFORM_HINGE, rod) in kinds
    hinge = next(v for v in report.violations if v.kind is LimitKind.BASE_HINGE)
    assert hinge.value == pytest.approx(72.0, abs=1e-9) and hinge.limit == pytest.approx(70.0)
    assert "hinge angle 72.0 deg exceeds the 70 deg maximum" in hinge.message()
    # rod length h / cos 72 = 647.2 mm is inside the range: no length violation
    assert all(v.unit == "deg" for v in report.violations)
    short = limit_violations(g, np.full(6, 560.0), np.zeros(6), np.zeros(6))
    assert [v.kind for v in short] == [LimitKind.ROD_TOO_SHORT] * 6
    assert short[0].message() == "rod 1 length 560.0 mm is below the 569 mm minimum"


def test_jacobian_matches_finite_differences() -> None:
    p = np.array([10.0, 10.0, 560.0])
    rot = matrix_from_euler_deg([12.0, 15.0, 10.0])
    j = jacobian(GEOM, p, rot)[0]
    eps = 1e-6
    numeric = np.zeros((6, 6))
    for k in range(3):
        dp = np.zeros(3)
        dp[k] = eps
        numeric[:, k] = (
            rod_lengths_mm(GEOM, p + dp, rot)[0] - rod_lengths_mm(GEOM, p - dp, rot)[0]
        ) / (2 * eps)
    for k in range(3):
        w = np.zeros(3)
        w[k] = eps
        from scipy.spatial.transform import Rotation

        rp = Rotation.from_rotvec(w).as_matrix() @ rot
        rm = Rotation.from_rotvec(-w).as_matrix() @ rot
        numeric[:, 3 + k] = (rod_lengths_mm(GEOM, p, rp)[0] - rod_lengths_mm(GEOM, p, rm)[0]) / (
            2 * eps
        )
    np.testing.assert_allclose(j, numeric, atol=1e-6)


def test_condition_number_grows_towards_a_singularity() -> None:
    good = condition_number(GEOM, [0.0, 0.0, 600.0], np.eye(3))[0]
    assert 1.0 <= good < 10.0
    # a flat platform (z -> 0) with horizontal rods loses stiffness along z
    flat = condition_number(GEOM, [0.0, 0.0, 5.0], np.eye(3))[0]
    assert flat > 10 * good


def test_geometry_rejects_bad_input() -> None:
    with pytest.raises(InvalidInputError, match="min < max"):
        HexapodGeometry.from_rings(rod_length_min_mm=800.0, rod_length_max_mm=569.0)
    with pytest.raises(InvalidInputError, match="radii"):
        HexapodGeometry.from_rings(base_radius_mm=-1.0)
    with pytest.raises(InvalidInputError, match=r"\(6, 3\)"):
        HexapodGeometry(base_joints_mm=np.zeros((5, 3)), platform_joints_mm=np.zeros((6, 3)))
    with pytest.raises(InvalidInputError):
        forward_kinematics(GEOM, np.full(6, np.nan), [0.0, 0.0, 600.0])


def test_batched_feasibility_report_per_pose() -> None:
    g = _vertical_geometry()
    z = np.array([600.0, 812.0, 560.0, 800.0])
    ik = inverse_kinematics(g, np.stack([np.zeros(4), np.zeros(4), z], axis=1), np.eye(3))
    reports = feasibility_reports(g, ik)
    assert [len(r) for r in reports] == [0, 6, 6, 0]
    assert reports[1][0].kind is LimitKind.ROD_TOO_LONG
    assert reports[2][0].kind is LimitKind.ROD_TOO_SHORT
    np.testing.assert_array_equal(feasible_mask(g, ik), [True, False, False, True])
