"""Path quality beyond the paper case: a sphere offset from the start-goal line, whose
shortest path (tangent-arc-tangent in the plane of start, goal and centre) is known in
closed form. Post-processed improved RRT* must find the short way round."""

from __future__ import annotations

import numpy as np
import pytest

from planning.planners import PostprocessConfig, Status, plan
from planning.pose import Pose
from planning.scene import Box, PlanningProblem, Scene, Sphere

CENTRE = np.array([4.0, 0.0, 580.0])
RADIUS = 7.5
S = np.array([0.0, 0.0, 550.0])
G = np.array([0.0, 0.0, 610.0])


def tangent_arc_tangent_mm(s: np.ndarray, g: np.ndarray, c: np.ndarray, r: float) -> float:
    """Shortest path from s to g around the ball (c, r), closed form."""
    ds, dg = np.linalg.norm(s - c), np.linalg.norm(g - c)
    phi = np.arccos(np.dot(s - c, g - c) / (ds * dg))
    a_s, a_g = np.arccos(r / ds), np.arccos(r / dg)
    if phi <= a_s + a_g:
        return float(np.linalg.norm(g - s))
    return float(np.sqrt(ds**2 - r**2) + np.sqrt(dg**2 - r**2) + r * (phi - a_s - a_g))


OPTIMUM_MM = tangent_arc_tangent_mm(S, G, CENTRE, RADIUS)


@pytest.fixture(scope="module")
def problem() -> PlanningProblem:
    scene = Scene(
        workspace=Box(np.array([-35.0, -35, 540]), np.array([45.0, 45, 620])),
        spheres=(Sphere(CENTRE, RADIUS, "offset"),),
    )
    return PlanningProblem(scene, Pose(S), Pose(G))


def test_closed_form_optimum():
    # centred on the segment: two 30 mm-away tangents and the arc between them
    on_line = tangent_arc_tangent_mm(S, G, np.array([0.0, 0, 580]), RADIUS)
    want = 2 * np.sqrt(30.0**2 - RADIUS**2) + RADIUS * (np.pi - 2 * np.arccos(RADIUS / 30.0))
    assert on_line == pytest.approx(want, rel=1e-12)
    # clear of the line: straight; 4 mm off: between the two
    assert tangent_arc_tangent_mm(S, G, np.array([20.0, 0, 580]), RADIUS) == pytest.approx(60.0)
    assert 60.0 < OPTIMUM_MM < on_line


# seeds whose post-processed path stayed on the far side of the sphere (1.02-1.06 x the
# optimum) when the post-processing kept the planner's homotopy class
FAR_SIDE_SEEDS = (8, 11, 13)


def test_post_processing_takes_the_short_way_round(problem):
    ratios = []
    for seed in (*FAR_SIDE_SEEDS, 0, 1, 2):
        r = plan(problem, "improved-rrt-star", seed, postprocessing=PostprocessConfig())
        assert r.status is Status.EXACT, r.reason
        ratio = r.path_length_mm / OPTIMUM_MM
        assert ratio >= 1.0, (seed, ratio)  # below the optimum would mean a cut obstacle
        assert ratio <= 1.01, (seed, ratio)
        pts = r.path.positions_mm
        widest = pts[int(np.argmax(np.hypot(pts[:, 0], pts[:, 1])))]
        assert widest[0] < 0.0  # round the -x side, as the optimum
        ratios.append(ratio)
    assert np.mean(ratios) <= 1.005


def test_alternatives_are_what_fixes_it(problem):
    off = PostprocessConfig(alternatives=0)
    worst = max(
        plan(problem, "improved-rrt-star", s, postprocessing=off).path_length_mm / OPTIMUM_MM
        for s in FAR_SIDE_SEEDS
    )
    assert worst > 1.02
