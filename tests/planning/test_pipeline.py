"""planning.pipeline: settings, recovery ladder, attempts, verdicts, bounded outputs."""

from __future__ import annotations

import dataclasses
import json
from pathlib import Path

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st
from motion_paths import detour, paper_problem

from app.schemas.case import load_case
from app.services.cases import problem_from_case
from planning.errors import InvalidInputError
from planning.pipeline import (
    DEFAULT_RECOVERY,
    MAX_BUFFER_MM,
    MotionSettings,
    OutputLimitError,
    PipelineSettings,
    RecoveryStep,
    Verdict,
    apply_step,
    check_output_bounds,
    derived_seed,
    docking_approach,
    robot_sample_count,
    run_motion,
    run_pipeline,
)
from planning.planners import PostprocessConfig, Status, plan
from planning.pose import Pose
from planning.scene import docking_problem, inflated_problem
from planning.validity import make_validators

PROBLEM = paper_problem()
EXAMPLES = Path(__file__).resolve().parents[2] / "examples"
ROBOT = MotionSettings(schedule="robot", compare_fits=False)


def docking() -> object:
    p = problem_from_case(load_case(EXAMPLES / "docking_bayonet.json"))
    return docking_problem(p.scene, p.start, p.goal)


# ---------------------------------------------------------------------- settings


@given(st.integers(0, 2**63 - 1), st.integers(1, 1000))
def test_derived_seed_is_deterministic_in_range_and_not_the_seed(seed: int, k: int) -> None:
    s = derived_seed(seed, k)
    assert s == derived_seed(seed, k)
    assert 0 <= s < 2**63
    assert s != seed and s != derived_seed(seed, k + 1)
    assert derived_seed(seed, 0) == seed


@pytest.mark.parametrize(
    ("kwargs", "words"),
    [
        ({"v_max_mm_s": 0.0}, ["v_max_mm_s", "0.0"]),
        ({"sample_rate_hz": float("nan")}, ["sample_rate_hz"]),
        ({"adjustments_per_day": 5}, ["adjustments_per_day", "5"]),
        ({"clearance_buffer_mm": 11.0}, ["clearance_buffer_mm", "11.0", "10"]),
        ({"schedule": "both"}, ["schedule", "both"]),
    ],
)
def test_motion_settings_are_bounded_and_say_which(kwargs: dict, words: list[str]) -> None:  # type: ignore[type-arg]
    with pytest.raises(InvalidInputError) as err:
        MotionSettings(**kwargs)
    for w in words:
        assert w in str(err.value)


def test_pipeline_settings_are_bounded() -> None:
    with pytest.raises(InvalidInputError, match="unknown planner"):
        PipelineSettings(planner="astar")
    with pytest.raises(InvalidInputError, match="time_budget_s"):
        PipelineSettings(time_budget_s=0.0)
    with pytest.raises(InvalidInputError, match="max_samples"):
        PipelineSettings(max_samples=1)
    with pytest.raises(InvalidInputError, match="unknown setting 'colour'"):
        PipelineSettings(recovery=(RecoveryStep("x", overrides=(("colour", 1),)),))
    with pytest.raises(InvalidInputError, match="buffer_factor"):
        RecoveryStep("x", buffer_factor=0.5)
    with pytest.raises(InvalidInputError, match="dock_approach_mm"):
        PipelineSettings(dock_approach_mm=25.0)


def test_apply_step_scales_the_buffer_with_floor_and_cap_and_overrides() -> None:
    s = PipelineSettings(motion=ROBOT)  # robot default buffer = fk tolerance 0.1 mm
    _, m = apply_step(s, RecoveryStep("x4", buffer_factor=4.0))
    assert m is not None and m.buffer_mm == pytest.approx(0.4)
    zero = PipelineSettings(motion=MotionSettings(clearance_buffer_mm=0.0))
    _, m = apply_step(zero, RecoveryStep("x2", buffer_factor=2.0, buffer_floor_mm=0.1))
    assert m is not None and m.buffer_mm == pytest.approx(0.1)
    big = PipelineSettings(motion=MotionSettings(clearance_buffer_mm=6.0))
    _, m = apply_step(big, RecoveryStep("x4", buffer_factor=4.0))
    assert m is not None and m.buffer_mm == MAX_BUFFER_MM
    top, m = apply_step(
        s, RecoveryStep("other", overrides=(("planner", "rrt-connect"), ("fit", "single")))
    )
    assert top.planner == "rrt-connect" and m is not None and m.fit.value == "single"
    assert top.motion == m


# ---------------------------------------------------------------------- bounded outputs


def test_output_bounds_refuse_before_planning_naming_option_count_and_limit() -> None:
    slow = PipelineSettings(motion=MotionSettings(schedule="robot", v_max_mm_s=1e-6))
    with pytest.raises(InvalidInputError) as err:
        check_output_bounds(PROBLEM, slow)
    msg = str(err.value)
    assert "v_max_mm_s = 1e-06" in msg and "max_samples" in msg and "200000" in msg
    derived = int(msg.split("would need ")[1].split(" samples")[0])
    assert derived > 200_000
    fixator = PipelineSettings(motion=MotionSettings(schedule="fixator", rate_mm_per_day=1e-6))
    with pytest.raises(InvalidInputError) as err:
        run_pipeline(PROBLEM, fixator, 0)  # refused before any planning
    msg = str(err.value)
    assert "rate_mm_per_day = 1e-06" in msg and "max_days" in msg and "3650" in msg
    check_output_bounds(PROBLEM, PipelineSettings(motion=ROBOT))  # defaults pass


def test_sample_lower_bound_is_below_the_real_count_and_exact_check_refuses() -> None:
    pts, rots = detour(PROBLEM, 9.5)
    out = run_motion(PROBLEM, pts, rots, ROBOT)
    assert out is not None and out.robot is not None
    n_real = out.robot.t_s.size
    assert robot_sample_count(out.trajectory.duration_s, ROBOT.sample_rate_hz) >= n_real
    check_output_bounds(PROBLEM, PipelineSettings(motion=ROBOT, max_samples=n_real))
    with pytest.raises(OutputLimitError, match=r"max_samples.*limit is 20 samples|limit is 20"):
        run_motion(PROBLEM, pts, rots, ROBOT, max_samples=20)


def test_the_fixator_buffer_is_one_graduation_and_at_least_the_fk_tolerance() -> None:
    """Graduation 0 ("no rounding") must not leave the fixator's motion unbuffered: it
    passes the same certificate as a robot's (FK within ``fk_tolerance_mm``)."""
    assert MotionSettings(schedule="fixator").buffer_mm == pytest.approx(0.5)
    assert MotionSettings(schedule="fixator", graduation_mm=1.0).buffer_mm == pytest.approx(1.0)
    assert MotionSettings(schedule="fixator", graduation_mm=0.0).buffer_mm == pytest.approx(0.1)
    tight = MotionSettings(schedule="fixator", graduation_mm=0.0, fk_tolerance_mm=0.3)
    assert tight.buffer_mm == pytest.approx(0.3)
    given_mm = MotionSettings(schedule="fixator", graduation_mm=0.0, clearance_buffer_mm=0.0)
    assert given_mm.buffer_mm == 0.0  # an explicit buffer is kept


def test_no_prescription_for_a_motion_the_certificate_refuses() -> None:
    """As the robot's schedule: a fixator prescription is made only for a certified motion
    (an uncertified one was given a usable prescription, and its order search could use
    up the time the recovery needed)."""
    pts, rots = detour(PROBLEM, 9.5)
    fixator = MotionSettings(schedule="fixator", compare_fits=False)
    ok = run_motion(PROBLEM, pts, rots, fixator)
    assert ok is not None and ok.certificate.passed and ok.fixator is not None
    # an FK tolerance no fit meets: the certificate refuses, no prescription is made
    strict = dataclasses.replace(fixator, fk_tolerance_mm=1e-9, clearance_buffer_mm=0.5)
    out = run_motion(PROBLEM, pts, rots, strict)
    assert out is not None and not out.certificate.passed
    assert out.fixator is None and not out.passed
    assert "fk_position_deviation" in out.failed and "schedule" not in out.failed


# ---------------------------------------------------------------------- pipeline


def test_plan_only_is_the_planner_result_one_attempt() -> None:
    r = run_pipeline(PROBLEM, PipelineSettings(), 3)
    ref = plan(PROBLEM, "improved-rrt-star", 3, postprocessing=PostprocessConfig())
    assert r.verdict is Verdict.PLANNED and r.ok
    assert len(r.attempts) == 1 and r.attempts[0].seed == 3 and r.attempts[0].certified
    assert r.plan is not None and r.plan.path is not None and ref.path is not None
    np.testing.assert_array_equal(r.plan.path.positions_mm, ref.path.positions_mm)
    assert r.motion is None and r.buffer_mm == 0.0


TIGHT = MotionSettings(
    schedule="robot", compare_fits=False, clearance_buffer_mm=0.0, sample_spacing_mm=4.0
)
"""No execution buffer and a coarse fit (one IK sample every 4 mm): the path hugs the sphere
and the fitted FK motion dips 0.01-0.03 mm into it (refused on every seed; with the default
0.25 mm sampling the fit follows the path closely enough to certify even without a buffer)."""


def test_recovery_ladder_records_every_attempt_and_is_reproducible() -> None:
    ladder = (
        RecoveryStep(
            "more time", overrides=(("planner_time_limit_s", 60.0),), for_failures=("planner",)
        ),
        RecoveryStep("buffer", seed_index=1, buffer_floor_mm=0.2),
    )
    r = run_pipeline(PROBLEM, PipelineSettings(motion=TIGHT, recovery=ladder), 0)
    first, second = r.attempts  # "more time" answers timeouts only: skipped
    assert first.status is Status.EXACT and first.failed == ("obstacle_clearance",)
    assert first.seed == 0 and first.clearance_buffer_mm == 0.0 and not first.certified
    assert second.certified and second.step == "buffer" and second.seed == derived_seed(0, 1)
    assert second.clearance_buffer_mm == pytest.approx(0.2) and second.index == 1
    assert r.verdict is Verdict.CERTIFIED and r.seed == second.seed and r.requested_seed == 0
    assert r.buffer_mm == pytest.approx(0.2) and "attempt 1: buffer" in r.reason
    json.dumps([a.as_dict() for a in r.attempts], allow_nan=False)
    # the record reproduces the certified plan with recovery off (status and cost)
    again = run_pipeline(
        PROBLEM,
        PipelineSettings(
            motion=dataclasses.replace(TIGHT, clearance_buffer_mm=second.clearance_buffer_mm),
            recovery=(),
        ),
        second.seed,
    )
    assert again.ok and again.plan is not None and r.plan is not None
    assert again.plan.status is r.plan.status
    assert again.plan.path_length_mm == pytest.approx(r.plan.path_length_mm, rel=1e-9)
    assert again.motion is not None and r.motion is not None
    assert again.motion.trajectory.duration_s == pytest.approx(
        r.motion.trajectory.duration_s, rel=1e-9
    )


def test_recovery_off_and_unrecoverable_failures_stop_at_once() -> None:
    r = run_pipeline(PROBLEM, PipelineSettings(motion=TIGHT, recovery=()), 0)
    assert r.verdict is Verdict.NOT_CERTIFIED and len(r.attempts) == 1 and not r.ok
    assert "recovery off" in r.reason and "obstacle_clearance" in r.reason
    assert r.motion is not None and not r.motion.passed  # the refused motion is kept to show
    # a goal inside the keep-out sphere: no buffer or seed can help
    bad = docking_problem(PROBLEM.scene, PROBLEM.start, Pose(np.array([5.0, 5, 582]), np.eye(3)))
    r = run_pipeline(bad, PipelineSettings(motion=ROBOT), 0)
    assert len(r.attempts) == 1 and r.attempts[0].status is Status.INVALID_GOAL
    assert r.verdict is Verdict.NOT_CERTIFIED and "not recoverable" in r.reason
    assert r.motion is None and r.motion_error is not None and "invalid_goal" in r.motion_error


def test_should_stop_is_a_verdict_and_progress_is_monotone() -> None:
    r = run_pipeline(PROBLEM, PipelineSettings(motion=ROBOT), 0, should_stop=lambda: True)
    assert r.verdict is Verdict.STOPPED and r.plan is None and r.attempts == ()
    calls = iter([False, True])  # plan once, then stop before the motion stage
    seen: list[float] = []
    r = run_pipeline(
        PROBLEM,
        PipelineSettings(motion=ROBOT),
        0,
        should_stop=lambda: next(calls, True),
        progress=seen.append,
    )
    assert r.verdict is Verdict.STOPPED and not r.ok and len(r.attempts) == 1
    assert r.attempts[0].failed == ("stopped",)
    assert seen[0] == 0.0 and seen[-1] == 1.0 and seen == sorted(seen)


def test_docking_approach_moves_the_ends_back_along_the_fragment_axis() -> None:
    p = docking()
    d = docking_approach(inflated_problem(p, 0.1), 3.0)  # type: ignore[arg-type]
    assert d.approach is not None and d.approach_mm == 3.0
    goal = p.goal  # type: ignore[attr-defined]
    np.testing.assert_allclose(d.approach.position_mm, goal.position_mm - [0.0, 0.0, 3.0])
    np.testing.assert_array_equal(d.approach.rotation, goal.rotation)
    assert d.problem.goal is d.approach
    mv = make_validators(p.scene)  # type: ignore[attr-defined]
    assert mv.check_motion(d.approach, goal)  # the straight stretch is valid in the real scene
    pts = np.array([d.problem.start.position_mm, d.approach.position_mm])
    rots = np.stack([d.problem.start.rotation, d.approach.rotation])
    full_p, full_r = d.full_path(pts, rots)
    np.testing.assert_array_equal(full_p[-1], goal.position_mm)
    np.testing.assert_array_equal(full_p[0], p.start.position_mm)  # type: ignore[attr-defined]
    assert full_p.shape[0] == full_r.shape[0] == 2 + (d.departure is not None) + 1
    # no bone: nothing changes
    same = docking_approach(PROBLEM, 3.0)
    assert same.problem is PROBLEM and same.approach is None and same.approach_mm == 0.0


def test_default_ladder_starts_with_the_straight_dock_and_uses_derived_seeds() -> None:
    first = DEFAULT_RECOVERY[0]
    assert dict(first.overrides)["dock_approach_mm"] > 0 and first.seed_index == 0
    s, _ = apply_step(PipelineSettings(motion=ROBOT), first)
    assert s.dock_approach_mm == dict(first.overrides)["dock_approach_mm"]
    assert len({s.name for s in DEFAULT_RECOVERY}) == len(DEFAULT_RECOVERY)
    assert any(s.seed_index > 0 for s in DEFAULT_RECOVERY)


def test_docking_case_certifies_with_the_straight_dock() -> None:
    # the bayonet docking case (examples/docking_bayonet.json); the bench runs 20 seeds
    p = docking()
    # a roomy planner limit: the outcome must not hinge on the machine's load
    settings = PipelineSettings(
        motion=ROBOT, dock_approach_mm=3.0, recovery=(), planner_time_limit_s=120.0
    )
    r = run_pipeline(p, settings, 4)  # type: ignore[arg-type]
    assert r.verdict is Verdict.CERTIFIED, r.reason
    (attempt,) = r.attempts
    assert attempt.dock_approach_mm == 3.0 and attempt.seed == 4
    assert r.motion is not None and r.motion.certificate.passed
    # the returned path ends with 3 mm of pure translation along the goal's axis
    assert r.plan is not None and r.plan.path is not None and r.plan.raw is not None
    pos, rot = r.plan.path.positions_mm, r.plan.path.rotations
    np.testing.assert_array_equal(pos[-1], p.goal.position_mm)  # type: ignore[attr-defined]
    np.testing.assert_allclose(pos[-2], [0.0, 0.0, 597.0], atol=1e-9)
    np.testing.assert_array_equal(rot[-2], rot[-1])
    np.testing.assert_allclose(r.plan.raw.positions_mm[-1], [0.0, 0.0, 597.0], atol=1.0)


def test_a_blocked_goal_goes_to_the_ladder_at_once() -> None:
    # examples/docking_6dof_case.json asked in the default (interpolated) orientation: the
    # requested attempt is answered without a search (its goal is blocked) and the
    # ladder's straight dock certifies; the record says why the first attempt failed
    case = problem_from_case(load_case(EXAMPLES / "docking_6dof_case.json"))
    p = docking_problem(case.scene, case.start, case.goal)
    settings = PipelineSettings(motion=ROBOT, planner_time_limit_s=120.0)
    r = run_pipeline(p, settings, 0)
    assert r.verdict is Verdict.CERTIFIED, r.reason
    first, second = r.attempts[:2]
    assert first.status is Status.APPROXIMATE and "the goal is blocked" in first.reason
    assert first.failed == ("planner",)
    assert second.step == "straight dock" and second.certified


def test_the_fixator_stage_keeps_to_the_time_budget() -> None:
    # a fixator prescription is hundreds of sessions of checked strut moves: the pipeline's
    # budget bounds it (before, only the planner and the attempts were bounded)
    settings = PipelineSettings(
        motion=MotionSettings(schedule="fixator", compare_fits=False),
        recovery=(),
        time_budget_s=1.0,  # the prescription alone takes about 1.5 s of CPU
    )
    r = run_pipeline(PROBLEM, settings, 0)
    assert r.motion is not None and r.motion.fixator is not None
    assert not r.motion.fixator.passed and not r.ok
    assert any("time budget" in n for n in r.motion.fixator.notes)


def test_an_invalid_goal_in_a_grown_zone_says_the_zone_was_grown() -> None:
    """A goal 1.5 mm clear of a keep-out sphere is invalid only in the scene grown by a
    2 mm execution buffer: the attempt's reason says so (it read as if the real goal were
    inside the sphere)."""
    goal = PROBLEM.goal.position_mm
    sphere = dataclasses.replace(
        PROBLEM.scene.spheres[0], center_mm=goal + np.array([6.5, 0.0, 0.0]), radius_mm=5.0
    )
    scene = dataclasses.replace(PROBLEM.scene, spheres=(sphere,))
    problem = dataclasses.replace(PROBLEM, scene=scene)
    motion = dataclasses.replace(ROBOT, clearance_buffer_mm=2.0)
    r = run_pipeline(problem, PipelineSettings(motion=motion, recovery=()), 0)
    (attempt,) = r.attempts
    assert attempt.status is Status.INVALID_GOAL
    assert "grown by this attempt's 2 mm execution buffer" in attempt.reason
    assert "grown by this attempt's 2 mm execution buffer" in r.reason
    # without the buffer the same goal is valid: nothing is said about a buffer
    plain = run_pipeline(problem, PipelineSettings(), 0)
    assert plain.attempts[0].status is Status.EXACT and "buffer" not in plain.reason
