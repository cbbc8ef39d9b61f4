"""The six planners on the paper case: validity re-checked independently, optimum bound,
seeding, statuses with reasons."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from planning.errors import InvalidInputError
from planning.planners import (
    PLANNER_NAMES,
    PLANNERS,
    ImprovedRRTStarConfig,
    PathSummary,
    PostprocessConfig,
    RRTStarConfig,
    Status,
    plan,
)
from planning.planners.base import CommonConfig
from planning.pose import Pose, interpolate
from planning.scene import Box, FragmentCylinder, PlanningProblem, Scene, Sphere
from planning.validity import StateValidator

START = Pose.from_euler_deg([10, 10, 560], [12, 15, 10])
GOAL = Pose.from_euler_deg([0, 0, 600], [0, 0, 0])


def paper_scene(**kw: object) -> Scene:
    return Scene(
        workspace=Box(np.array([-35.0, -35, 540]), np.array([45.0, 45, 620])),
        spheres=(Sphere(np.array([5.0, 5, 580]), 7.5, "keep-out"),),
        **kw,  # type: ignore[arg-type]
    )


OPTIMUM_MM = 45.10678  # shared/cases/paper.json: tangent-arc-tangent around the sphere
CENTRE = np.array([5.0, 5.0, 580.0])
RADIUS = 7.5


@pytest.fixture(scope="module")
def problem() -> PlanningProblem:
    return PlanningProblem(paper_scene(), START, GOAL)


def dense_recheck(scene: Scene, path: PathSummary, step_mm: float = 0.05) -> None:
    """Independent dense re-check: every edge sampled <= 0.05 mm and <= 0.05 deg."""
    sv = StateValidator(scene)
    for k in range(path.nodes - 1):
        a = Pose(path.positions_mm[k], path.rotations[k])
        b = Pose(path.positions_mm[k + 1], path.rotations[k + 1])
        length = float(np.linalg.norm(b.position_mm - a.position_mm))
        angle = float(np.arccos(np.clip((np.trace(a.rotation.T @ b.rotation) - 1) / 2, -1, 1)))
        n = max(2, int(np.ceil(max(length / step_mm, np.rad2deg(angle) / 0.05))) + 1)
        pos, rot = interpolate(a, b, np.linspace(0.0, 1.0, n))
        # obstacle distance computed here, not by the planning code
        for sphere in scene.spheres:
            d = np.linalg.norm(pos - sphere.center_mm, axis=1)
            assert d.min() > sphere.radius_mm, (
                f"edge {k} enters sphere by {sphere.radius_mm - d.min()}"
            )
        assert np.all(pos >= scene.workspace.low_mm) and np.all(pos <= scene.workspace.high_mm)
        check = sv.check(pos, rot)
        assert check.valid.all(), (
            f"edge {k}: {sv.reason(Pose(pos[~check.valid][0], rot[~check.valid][0]))}"
        )


def assert_ends_exact(path: PathSummary) -> None:
    np.testing.assert_array_equal(path.positions_mm[0], START.position_mm)
    np.testing.assert_array_equal(path.positions_mm[-1], GOAL.position_mm)
    np.testing.assert_allclose(path.rotations[0], START.rotation, atol=1e-15)
    np.testing.assert_allclose(path.rotations[-1], GOAL.rotation, atol=1e-15)


@pytest.mark.parametrize("name", PLANNER_NAMES)
def test_every_returned_path_is_valid_and_not_shorter_than_the_optimum(problem, name):
    seeds = range(12) if name != "improved-rrt-star" else range(20)
    for seed in seeds:
        r = plan(problem, name, seed, postprocessing=PostprocessConfig())
        assert r.status is Status.EXACT, (name, seed, r.reason)
        for path in (r.raw, r.path):
            assert path is not None
            assert_ends_exact(path)
            dense_recheck(problem.scene, path)
            assert path.path_length_mm >= OPTIMUM_MM - 1e-9, (name, seed, path.path_length_mm)
        assert r.path.path_length_mm <= r.raw.path_length_mm + 1e-9
        # rotation coupled to progress: a monotone path turns exactly the start-goal angle
        assert r.path.rotation_deg >= 20.876543 - 1e-6
        assert r.path_nodes == r.raw.nodes and r.total_nodes >= r.path_nodes
        assert 0 < r.node_utilization <= 1
        assert r.edges_mm.ndim == 3 and r.edges_mm.shape[1:] == (2, 3)
        assert r.states_checked > 0 and r.motions_checked > 0


def test_improved_postprocessed_golden(problem):
    lengths = [
        plan(problem, "improved-rrt-star", s, postprocessing=PostprocessConfig()).path_length_mm
        for s in range(10)
    ]
    assert min(lengths) >= OPTIMUM_MM
    assert np.mean(lengths) <= 1.005 * OPTIMUM_MM


@pytest.mark.parametrize("name", PLANNER_NAMES)
def test_same_seed_same_result(problem, name):
    a = plan(problem, name, 7)
    b = plan(problem, name, 7)
    c = plan(problem, name, 8)
    np.testing.assert_array_equal(a.raw.positions_mm, b.raw.positions_mm)
    assert a.total_nodes == b.total_nodes
    assert (
        not np.array_equal(a.raw.positions_mm, c.raw.positions_mm) or a.total_nodes != c.total_nodes
    )


@pytest.mark.parametrize("name", PLANNER_NAMES)
def test_invalid_start_and_goal_are_statuses_with_reasons(problem, name):
    inside = Pose.from_euler_deg([5, 5, 582], [0, 0, 0])
    r = plan(PlanningProblem(problem.scene, inside, GOAL), name, 0)
    assert r.status is Status.INVALID_START
    assert "keep-out sphere 0" in r.reason and "the start pose" in r.reason
    assert r.path is None and r.path_nodes == 0
    far = Pose.from_euler_deg([0, 0, 600], [0, 80, 0])
    r = plan(PlanningProblem(problem.scene, START, far), name, 0)
    assert r.status is Status.INVALID_GOAL
    assert "the goal pose" in r.reason and ("hinge" in r.reason or "rod" in r.reason)


def test_approximate_and_timeout(problem):
    r = plan(problem, "rrt-star", 0, config=RRTStarConfig(attempt_max=3))
    assert r.status is Status.APPROXIMATE and "attempt_max = 3" in r.reason
    assert r.raw is not None and r.raw.nodes >= 1
    np.testing.assert_array_equal(r.raw.positions_mm[0], START.position_mm)
    cfg = RRTStarConfig(attempt_max=10**6, common=CommonConfig(time_limit_s=1e-4))
    r = plan(problem, "rrt-star", 0, config=cfg)
    assert r.status in (Status.TIMEOUT, Status.EXACT)


def test_literal_paper_sampling_constraint_is_reported_not_raised(problem):
    cfg = dataclasses.replace(ImprovedRRTStarConfig(), stall_reset_iterations=0, attempt_max=800)
    statuses = {plan(problem, "improved-rrt-star", s, config=cfg).status for s in range(6)}
    assert statuses <= {Status.EXACT, Status.APPROXIMATE}


def test_config_bounds_are_enforced():
    with pytest.raises(InvalidInputError):
        RRTStarConfig(step_mm=0.0)
    with pytest.raises(InvalidInputError):
        ImprovedRRTStarConfig(xi0=1.5)
    with pytest.raises(InvalidInputError):
        CommonConfig(translation_resolution_mm=1.0)
    with pytest.raises(InvalidInputError):
        plan(PlanningProblem(paper_scene(), START, GOAL), "nope", 0)
    assert set(PLANNERS) == {
        "rrt-star",
        "improved-rrt-star",
        "prm",
        "lazy-prm",
        "rrt-connect",
        "lazy-rrt",
    }


def test_pure_rotation():
    scene = paper_scene()
    a = Pose.from_euler_deg([20, 20, 600], [5, 0, 0])
    b = Pose.from_euler_deg([20, 20, 600], [0, 0, 0])
    r = plan(PlanningProblem(scene, a, b), "prm", 0)
    assert r.status is Status.EXACT and r.raw.nodes == 2
    assert r.rotation_deg == pytest.approx(5.0)


def test_solid_model_plan_is_valid_under_dense_recheck():
    # the reference point's straight line clears this sphere; the fragment below it does not
    scene = Scene(
        workspace=paper_scene().workspace,
        spheres=(Sphere(np.array([5.0, 5.0, 565.0]), 4.0, "beside"),),
        fragment=FragmentCylinder(4.0, 30.0),
    )
    problem = PlanningProblem(scene, START, GOAL)
    sv = StateValidator(scene)
    assert sv.is_valid(START) and sv.is_valid(GOAL)
    for name in ("improved-rrt-star", "rrt-connect"):
        r = plan(problem, name, 1, postprocessing=PostprocessConfig())
        assert r.status is Status.EXACT, r.reason
        dense_recheck(scene, r.path)
        dense_recheck(scene, r.raw)
