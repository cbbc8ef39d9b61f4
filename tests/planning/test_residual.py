"""Residual correction: pose algebra, the geometry in the fragment frame, FK of the readings,
the corrected goal, continued day numbering, and the follow-up round trip."""

from __future__ import annotations

import dataclasses
from typing import Any

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from planning.pipeline import MotionSettings, PipelineSettings, run_pipeline
from planning.pose import Pose
from planning.residual import (
    FollowUpInputError,
    compose,
    continue_prescription,
    geometry_with_mounting,
    inverse,
    pose_error,
    pose_from_readings,
    readings_on_day,
    relative,
    residual_correction,
)
from planning.robot import (
    HexapodGeometry,
    default_geometry,
    forward_kinematics,
    inverse_kinematics,
    rod_lengths_mm,
)
from planning.scene import Box, PlanningProblem, Scene, Sphere

G0 = default_geometry()
PAPER_START = Pose.from_euler_deg([10.0, 10.0, 560.0], [12.0, 15.0, 10.0])
PAPER_GOAL = Pose.from_euler_deg([0.0, 0.0, 600.0], [0.0, 0.0, 0.0])
M_TRUE = Pose.from_euler_deg([1.5, -1.0, 0.8], [1.0, -0.8, 0.6])
"""A known small mounting error: 2 mm and 1.4 deg between the ring and the fragment."""

coord = st.floats(-5.0, 5.0, allow_nan=False)
angle = st.floats(-8.0, 8.0, allow_nan=False)


@st.composite
def poses(draw: Any, centre: tuple[float, float, float] = (0.0, 0.0, 0.0)) -> Pose:
    p = [c + draw(coord) for c in centre]
    return Pose.from_euler_deg(p, [draw(angle), draw(angle), draw(angle)])


def _close(a: Pose, b: Pose, mm: float = 1e-9, deg: float = 1e-9) -> bool:
    e_mm, e_deg = pose_error(a, b)
    return e_mm <= mm and e_deg <= deg


@given(poses(), poses())
def test_compose_inverse_relative_are_a_group(a: Pose, b: Pose) -> None:
    identity = Pose(np.zeros(3))
    assert _close(compose(a, inverse(a)), identity)
    assert _close(relative(a, compose(a, b)), b)
    assert _close(inverse(compose(a, b)), compose(inverse(b), inverse(a)))


@settings(max_examples=50, deadline=None)
@given(poses((5.0, 5.0, 580.0)), poses())
def test_fragment_geometry_gives_the_rings_strut_lengths_and_hinges(a: Pose, m: Pose) -> None:
    """rods_{g'}(A) = rods_{g0}(A M^-1), and the twelve hinge angles too."""
    g = geometry_with_mounting(G0, m)
    ring = compose(a, inverse(m))
    ik_f = inverse_kinematics(g, a.position_mm, a.rotation)
    ik_r = inverse_kinematics(G0, ring.position_mm, ring.rotation)
    np.testing.assert_allclose(ik_f.rod_lengths_mm, ik_r.rod_lengths_mm, atol=1e-9)
    np.testing.assert_allclose(ik_f.hinge_deg, ik_r.hinge_deg, atol=1e-7)


def test_identity_mounting_keeps_the_geometry_and_rings_refuse_an_offset() -> None:
    assert geometry_with_mounting(G0, Pose(np.zeros(3))) is G0
    rings = HexapodGeometry.from_rings(ring_tube_radius_mm=5.0)
    with pytest.raises(ValueError, match="ring_tube_radius_mm"):
        geometry_with_mounting(rings, M_TRUE)


@settings(max_examples=30, deadline=None)
@given(poses((5.0, 5.0, 580.0)))
def test_fk_of_the_readings_returns_the_pose_they_were_read_at(p: Pose) -> None:
    """fk(ik(P)) == P, from the nearby guess the prescription gives."""
    q = rod_lengths_mm(G0, p.position_mm, p.rotation)[0]
    guess = Pose(p.position_mm + 3.0, np.eye(3))
    assert _close(pose_from_readings(G0, q, [guess]), p, 1e-8, 1e-8)


def test_readings_out_of_range_name_the_strut_value_and_limit() -> None:
    q = rod_lengths_mm(G0, PAPER_START.position_mm, PAPER_START.rotation)[0].copy()
    q[3] = 812.5
    with pytest.raises(FollowUpInputError) as err:
        pose_from_readings(G0, q, [PAPER_START])
    assert err.value.field == "strut_readings_mm[3]"
    assert (err.value.value, err.value.limit) == (812.5, 800.0)
    assert "strut 4 reading 812.5 mm exceeds" in str(err.value)
    q[3] = 500.0
    with pytest.raises(FollowUpInputError, match="below the strut's 569 mm minimum"):
        pose_from_readings(G0, q, [PAPER_START])


def test_readings_without_a_reachable_pose_are_refused() -> None:
    """In range one by one, but no frame pose with the hinges in range has these lengths."""
    q = np.array([570.0, 799.0, 570.0, 799.0, 570.0, 799.0])
    with pytest.raises(FollowUpInputError) as err:
        pose_from_readings(G0, q, [PAPER_START, PAPER_GOAL])
    assert err.value.field == "strut_readings_mm"
    assert "no reachable frame pose" in str(err.value)


@given(poses((5.0, 5.0, 580.0)), poses())
@settings(max_examples=30, deadline=None)
def test_correction_recovers_the_mounting_and_its_goal_puts_the_fragment_on_the_goal(
    p: Pose, m: Pose
) -> None:
    q = rod_lengths_mm(G0, p.position_mm, p.rotation)[0]
    a = compose(p, m)  # the radiographs see the fragment where the ring carries it
    c = residual_correction(G0, q, a, PAPER_GOAL, guesses=[p])
    assert _close(c.mounting, m, 1e-8, 1e-8)
    assert _close(compose(c.platform_goal, c.mounting), PAPER_GOAL, 1e-8, 1e-8)
    # the fragment geometry's FK of the goal readings is the fragment goal itself
    back = pose_from_readings(c.geometry, c.goal_readings_mm, [PAPER_GOAL])
    assert _close(back, PAPER_GOAL, 1e-8, 1e-8)
    # finishing the old plan (nominal mounting) leaves the fragment at A_goal M
    assert c.uncorrected_goal_error_mm == pytest.approx(
        pose_error(compose(PAPER_GOAL, m), PAPER_GOAL)[0], abs=1e-8
    )


def test_a_previous_mounting_is_composed_not_replaced() -> None:
    """Second follow-up: the predicted fragment is P M0, the new M is P^-1 A (not M0 M)."""
    m0 = Pose.from_euler_deg([0.5, 0.2, -0.3], [0.4, 0.0, -0.2])
    p = Pose.from_euler_deg([6.0, 5.0, 575.0], [6.0, 8.0, 5.0])
    q = rod_lengths_mm(G0, p.position_mm, p.rotation)[0]
    a = compose(p, M_TRUE)
    c = residual_correction(G0, q, a, PAPER_GOAL, previous_mounting=m0, guesses=[a])
    assert _close(c.predicted_fragment, compose(p, m0), 1e-8, 1e-8)
    assert _close(c.mounting, M_TRUE, 1e-8, 1e-8)


SCHEDULE = {
    "total_days": 3,
    "rows": [
        {"day": 0, "session": 0, "readings_mm": [600.0] * 6},
        {"day": 1, "session": 1, "readings_mm": [600.5] * 6},
        {"day": 2, "session": 1, "readings_mm": [601.0] * 6},
        {"day": 3, "session": 1, "readings_mm": [601.5] * 6},
    ],
}


def test_readings_on_day_and_a_day_beyond_the_prescription() -> None:
    np.testing.assert_array_equal(readings_on_day(SCHEDULE, 0), [600.0] * 6)
    np.testing.assert_array_equal(readings_on_day(SCHEDULE, 2), [601.0] * 6)
    with pytest.raises(FollowUpInputError) as err:
        readings_on_day(SCHEDULE, 4)
    assert (err.value.field, err.value.value, err.value.limit) == ("day", 4, 3)


def test_day_numbering_continues_from_the_follow_up_day() -> None:
    new = {
        "total_days": 2,
        "rows": [
            {"day": 0, "session": 0, "readings_mm": [600.7] * 6},
            {"day": 1, "session": 1, "readings_mm": [601.2] * 6},
            {"day": 1, "session": 2, "readings_mm": [601.4] * 6},
            {"day": 2, "session": 1, "readings_mm": [601.9] * 6},
        ],
    }
    out = continue_prescription(SCHEDULE, new, 2, [600.7] * 6)
    days = [(r["day"], r["phase"], r["prescription_day"]) for r in out["rows"]]
    assert days == [
        (0, "history", 0),
        (1, "history", 1),
        (2, "history", 2),
        (2, "follow-up", 0),
        (3, "correction", 1),
        (3, "correction", 1),
        (4, "correction", 2),
    ]
    assert (out["first_day"], out["last_day"], out["correction_days"]) == (3, 4, 2)


# --------------------------------------------------------------------------------------
# the round trip (issue 10's must-show)
# --------------------------------------------------------------------------------------

FIXATOR = PipelineSettings(motion=MotionSettings(schedule="fixator"), recovery=())


def _paper_problem(geometry: HexapodGeometry, start: Pose) -> PlanningProblem:
    scene = Scene(
        workspace=Box(np.array([-35.0, -35.0, 540.0]), np.array([45.0, 45.0, 620.0])),
        geometry=geometry,
        spheres=(Sphere(np.array([5.0, 5.0, 580.0]), 7.5),),
    )
    return PlanningProblem(scene=scene, start=start, goal=PAPER_GOAL)


@pytest.fixture(scope="module")
def first_plan() -> dict[str, Any]:
    result = run_pipeline(_paper_problem(G0, PAPER_START), FIXATOR, 0)
    assert result.ok, result.reason
    assert result.motion is not None and result.motion.fixator is not None
    return result.motion.fixator.as_dict()


def test_follow_up_round_trip_reaches_the_true_goal(first_plan: dict[str, Any]) -> None:
    """Plan, turn the struts for k days with the fragment mounted off by M_TRUE, read the
    struts (on the graduation), measure the true fragment, re-plan: the fragment reaches the
    true goal within 0.1 mm / 0.1 deg (the motion); the prescription within its rounding."""
    k = 100
    g = first_plan["graduation_mm"]
    readings = readings_on_day(first_plan, k)
    # FK from the readings is the prescription's own pose of that day
    row = [r for r in first_plan["rows"] if r["day"] <= k][-1]
    ring_now = pose_from_readings(G0, readings, [PAPER_START])
    np.testing.assert_allclose(ring_now.position_mm, row["position_mm"], atol=1e-3)
    np.testing.assert_allclose(ring_now.euler_deg, row["euler_deg"], atol=1e-3)
    true_fragment = compose(ring_now, M_TRUE)
    read = np.round(readings / g) * g  # as read on the strut scale
    c = residual_correction(G0, read, true_fragment, PAPER_GOAL, guesses=[PAPER_START])
    assert c.uncorrected_goal_error_mm > 1.5  # finishing the old plan misses by ~2 mm

    problem = dataclasses.replace(
        _paper_problem(c.geometry, c.measured_fragment), start=c.measured_fragment
    )
    again = run_pipeline(problem, FIXATOR, 0)
    assert again.ok, again.reason
    motion = again.motion
    assert motion is not None and motion.fixator is not None
    # the certified motion: its last rod lengths, on the real (ring) frame, with the true mounting
    traj = motion.trajectory
    end_lengths = traj.evaluate([traj.duration_s], 0)[0]
    ring_end = forward_kinematics(
        G0, end_lengths, c.platform_goal.position_mm, c.platform_goal.rotation
    ).pose(0)
    e_mm, e_deg = pose_error(compose(ring_end, M_TRUE), PAPER_GOAL)
    assert e_mm <= 0.1 and e_deg <= 0.1
    # the prescription's final readings: the fragment is off only by their rounding, which
    # the prescription itself reports (and keeps within one graduation)
    rx = motion.fixator
    last = rx.sessions[-1].readings_mm
    np.testing.assert_allclose(last / g, np.round(last / g), atol=1e-9)
    ring_rx = pose_from_readings(G0, last, [c.platform_goal])
    r_mm, r_deg = pose_error(compose(ring_rx, M_TRUE), PAPER_GOAL)
    assert r_mm == pytest.approx(rx.final_position_error_mm, abs=1e-6)
    assert r_deg == pytest.approx(rx.final_rotation_error_deg, abs=1e-6)
    assert r_mm <= g and r_deg <= rx.settings.final_rotation_tolerance_deg
    # and it continues the old one: day 0 of the new prescription is today's readings
    np.testing.assert_allclose(rx.start_strut_lengths_mm, read, atol=1e-7)
    rows = continue_prescription(first_plan, rx.as_dict(), k, read)["rows"]
    assert next(r["day"] for r in rows if r["phase"] == "correction") == k + 1
    assert max(r["day"] for r in rows) == k + rx.total_days


# a 0.1 mm scale makes ~5x the sessions of the default: the wall-clock budget is raised
# so that the outcome does not depend on the machine's load (60 s is the default)
FINE = PipelineSettings(
    motion=MotionSettings(schedule="fixator", graduation_mm=0.1),
    recovery=(),
    time_budget_s=900.0,
)


@pytest.mark.slow
def test_follow_up_prescription_on_a_fine_scale_ends_on_the_true_goal() -> None:
    """The issue's round trip with the PRESCRIPTION's last readings as the final pose: on a
    0.1 mm strut scale (a fine-adjustment strut) the fragment, mounted off by M_TRUE, ends
    within 0.1 mm / 0.1 deg of the true goal once the follow-up's readings are turned (on the
    default 0.5 mm scale the lattice itself is ~0.2 mm coarse: see the test above)."""
    first = run_pipeline(_paper_problem(G0, PAPER_START), FINE, 0)
    assert first.ok, first.reason
    assert first.motion is not None and first.motion.fixator is not None
    plan = first.motion.fixator.as_dict()
    g = plan["graduation_mm"]
    assert g == pytest.approx(0.1)
    k = 60
    ring_now = pose_from_readings(G0, readings_on_day(plan, k), [PAPER_START])
    true_fragment = compose(ring_now, M_TRUE)
    read = np.round(readings_on_day(plan, k) / g) * g
    c = residual_correction(G0, read, true_fragment, PAPER_GOAL, guesses=[PAPER_START])
    assert c.uncorrected_goal_error_mm > 1.5
    problem = dataclasses.replace(
        _paper_problem(c.geometry, c.measured_fragment), start=c.measured_fragment
    )
    again = run_pipeline(problem, FINE, 0)
    assert again.ok, again.reason
    assert again.motion is not None and again.motion.fixator is not None
    last = again.motion.fixator.sessions[-1].readings_mm
    np.testing.assert_allclose(last / g, np.round(last / g), atol=1e-6)  # on the scale
    ring_rx = pose_from_readings(G0, last, [c.platform_goal])
    r_mm, r_deg = pose_error(compose(ring_rx, M_TRUE), PAPER_GOAL)
    assert r_mm <= 0.1 and r_deg <= 0.1
