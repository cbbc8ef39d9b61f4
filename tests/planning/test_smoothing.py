"""Smoothing keeps the endpoints exactly and never returns a curve less safe than its input."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from motion_paths import detour, paper_problem

from planning.certify import (
    CertificateLimits,
    certify_trajectory,
    scene_state_margins,
    state_margins,
)
from planning.errors import InvalidInputError
from planning.pose import Pose, interpolate, matrix_from_euler_deg
from planning.robot import rod_lengths_mm
from planning.smoothing import (
    SmoothingSettings,
    SmoothingStatus,
    control_polygon_spline,
    smooth_path,
)
from planning.trajectory import fit_trajectory

PROBLEM = paper_problem()
MARGINS = scene_state_margins(PROBLEM.scene)


def _clearance(path_positions: np.ndarray) -> float:
    c = PROBLEM.scene.spheres[0]
    return float(np.min(np.linalg.norm(path_positions - c.center_mm, axis=1)) - c.radius_mm)


def test_paper_detour_smooths_at_once_and_reports_figures() -> None:
    pts, rots = detour(PROBLEM, 9.5)
    res = smooth_path(PROBLEM.start, PROBLEM.goal, pts, rots, MARGINS)
    assert res.status is SmoothingStatus.SMOOTHED and res.passed
    # golden: polygon 48.32 mm, curve 46.65 mm (corners cut), curvature ~0.167 / mm
    assert res.input_length_mm == pytest.approx(48.323, abs=1e-3)
    assert res.length_mm == pytest.approx(46.651, abs=1e-3)
    assert 0.1 < res.max_curvature_per_mm < 0.25
    assert res.worst_margins["obstacle_clearance"] == pytest.approx(1.60, abs=0.01)
    assert res.rotation_deg == pytest.approx(20.88, abs=0.05)


def test_naive_spline_cuts_the_sphere_and_the_repaired_curve_certifies() -> None:
    pts, rots = detour(PROBLEM, 7.6)  # polygon clears the sphere by >= 0.1 mm
    naive = control_polygon_spline(PROBLEM.start, PROBLEM.goal, pts, rots)
    dense = naive.dense(0.05)
    assert _clearance(dense.positions_mm) < -0.05  # the paper's plain B-spline cuts it

    res = smooth_path(PROBLEM.start, PROBLEM.goal, pts, rots, MARGINS)
    assert res.status is SmoothingStatus.REPAIRED and res.passed
    assert res.repair_rounds >= 1
    assert res.worst_margins["obstacle_clearance"] >= 0.0
    assert _clearance(res.path.dense(0.02).positions_mm) >= 0.0

    # ... and the timed motion the robot makes along it passes the certificate
    d = res.path.dense(0.1)
    u, pos, rot = res.path.at_arc_length(np.linspace(0.0, 1.0, 200))
    s = np.interp(u, d.u, d.s_pose_mm)
    traj = fit_trajectory(s, rod_lengths_mm(PROBLEM.scene.geometry, pos, rot))
    desired = res.path.dense(0.02)
    cert = certify_trajectory(
        PROBLEM, traj, desired.positions_mm, desired.rotations, CertificateLimits(2.0, 1.0)
    )
    assert cert.passed, cert.failed
    assert cert.condition("obstacle_clearance").worst_margin >= 0.0


def test_repair_without_rounds_falls_back_to_the_input_polyline() -> None:
    pts, rots = detour(PROBLEM, 7.6)
    res = smooth_path(
        PROBLEM.start, PROBLEM.goal, pts, rots, MARGINS, SmoothingSettings(max_repair_rounds=0)
    )
    assert res.status is SmoothingStatus.FALLBACK_POLYLINE
    assert res.path.kind == "polyline" and res.passed  # the polygon itself is valid
    p, _ = res.path.evaluate(np.linspace(0, 1, 7))
    assert np.allclose(p[0], pts[0]) and np.allclose(p[-1], pts[-1])


def test_invalid_input_is_never_made_worse() -> None:
    # the straight start-goal segment passes through the sphere centre
    pts = np.stack([PROBLEM.start.position_mm, PROBLEM.goal.position_mm])
    rots = np.stack([PROBLEM.start.rotation, PROBLEM.goal.rotation])
    res = smooth_path(PROBLEM.start, PROBLEM.goal, pts, rots, MARGINS)
    assert not res.passed
    assert res.input_worst_margins["obstacle_clearance"] == pytest.approx(-7.5, abs=1e-6)
    for k, v in res.worst_margins.items():
        assert v >= min(0.0, res.input_worst_margins[k]) - 1e-12


def test_pure_rotation_path() -> None:
    scene = dataclasses.replace(PROBLEM.scene, spheres=())
    goal = Pose(PROBLEM.start.position_mm, PROBLEM.goal.rotation)
    pts = np.stack([PROBLEM.start.position_mm, goal.position_mm])
    rots = np.stack([PROBLEM.start.rotation, goal.rotation])
    res = smooth_path(PROBLEM.start, goal, pts, rots, scene_state_margins(scene))
    assert res.passed and res.length_mm == pytest.approx(0.0, abs=1e-9)
    assert res.rotation_deg == pytest.approx(
        np.rad2deg(np.arccos((np.trace(PROBLEM.start.rotation) - 1) / 2)), abs=1e-6
    )
    assert res.max_curvature_per_mm == 0.0


def test_bad_inputs_are_rejected_with_a_reason() -> None:
    pts, rots = detour(PROBLEM, 9.5)
    shifted = pts.copy()
    shifted[0] += 1.0
    with pytest.raises(InvalidInputError, match="start exactly"):
        smooth_path(PROBLEM.start, PROBLEM.goal, shifted, rots, MARGINS)
    same = np.stack([PROBLEM.start.position_mm] * 3)
    with pytest.raises(InvalidInputError, match="zero length"):
        smooth_path(
            PROBLEM.start, PROBLEM.start, same, np.stack([PROBLEM.start.rotation] * 3), MARGINS
        )
    with pytest.raises(InvalidInputError):
        SmoothingSettings(resolution_mm=0.0)


OPEN_SCENE = dataclasses.replace(PROBLEM.scene, spheres=())
OPEN_MARGINS = scene_state_margins(OPEN_SCENE)
coord = st.tuples(st.floats(-30.0, 40.0), st.floats(-30.0, 40.0), st.floats(545.0, 615.0)).map(
    np.array
)
angles = st.tuples(st.floats(-15, 15), st.floats(-15, 15), st.floats(-15, 15)).map(np.array)


@settings(max_examples=25)
@given(
    start_p=coord,
    goal_p=coord,
    start_e=angles,
    goal_e=angles,
    mids=st.lists(coord, min_size=0, max_size=4),
)
def test_smoothing_keeps_endpoints_and_validity(
    start_p: np.ndarray,
    goal_p: np.ndarray,
    start_e: np.ndarray,
    goal_e: np.ndarray,
    mids: list[np.ndarray],
) -> None:
    start = Pose(start_p, matrix_from_euler_deg(start_e))
    goal = Pose(goal_p, matrix_from_euler_deg(goal_e))
    pts = np.array([start_p, *mids, goal_p])
    if np.min(np.linalg.norm(np.diff(pts, axis=0), axis=1)) < 1e-3:
        return
    length = np.concatenate([[0.0], np.cumsum(np.linalg.norm(np.diff(pts, axis=0), axis=1))])
    _, rots = interpolate(start, goal, length / length[-1])
    res = smooth_path(start, goal, pts, rots, OPEN_MARGINS, SmoothingSettings(resolution_mm=0.5))
    p, r = res.path.evaluate([0.0, 1.0])
    assert np.array_equal(p[0], start.position_mm) and np.array_equal(r[0], start.rotation)
    assert np.array_equal(p[1], goal.position_mm) and np.array_equal(r[1], goal.rotation)
    for k, v in res.worst_margins.items():
        assert v >= min(0.0, res.input_worst_margins[k]) - 1e-12
    # the claim holds on an independent, finer sampling too (up to the sampling step)
    d = res.path.dense(0.25)
    fine = state_margins(OPEN_SCENE, d.positions_mm, d.rotations)
    assert np.min(fine["workspace"]) >= min(0.0, res.input_worst_margins["workspace"]) - 0.5
