"""Hand-built planner-style polylines on the paper case, shared by the motion tests.

``detour(problem, rho)``: start -> four corners of the regular octagon circumscribing a
circle of radius ``rho`` about the keep-out sphere centre (in the plane of the
start-goal segment and the direction (1, -1, 0)) -> goal. Every edge stays at least
``rho - r`` outside the 7.5 mm sphere; with ``rho = 9.5`` the plain cubic B-spline of this
polygon is valid, with ``rho = 7.6`` it cuts the sphere at the corners (the uniform
cubic B-spline of a regular octagon dips to 0.977 of the inscribed radius).
Rotations: slerp start -> goal by the fraction of polyline length.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from app.schemas.case import load_case
from app.services.cases import problem_from_case
from planning.pose import interpolate
from planning.scene import PlanningProblem

PAPER_CASE = Path(__file__).resolve().parents[1] / "examples" / "paper_case.json"


def paper_problem() -> PlanningProblem:
    return problem_from_case(load_case(PAPER_CASE))


def detour(problem: PlanningProblem, rho: float) -> tuple[np.ndarray, np.ndarray]:
    s = problem.start.position_mm
    g = problem.goal.position_mm
    c = problem.scene.spheres[0].center_mm
    a = (g - s) / np.linalg.norm(g - s)
    d = np.array([1.0, -1.0, 0.0]) / np.sqrt(2.0)
    d = d - a * (d @ a)
    d /= np.linalg.norm(d)
    rc = rho / np.cos(np.pi / 8)
    corners = [
        c + rc * (np.cos(t) * a + np.sin(t) * d) for t in np.deg2rad([157.5, 112.5, 67.5, 22.5])
    ]
    pts = np.array([s, *corners, g])
    length = np.concatenate([[0.0], np.cumsum(np.linalg.norm(np.diff(pts, axis=0), axis=1))])
    _, rots = interpolate(problem.start, problem.goal, length / length[-1])
    return pts, rots
