"""A fixator graduation no day can turn is refused before planning, naming field, value and
limit (it ran the whole recovery ladder, 16-55 s, and the answer named a planner timeout).

One graduation of a strut alone moves the fragment's farthest point by ``graduation x`` its
first-order cost; a session turns whole graduations, so when every strut's one graduation
is more than a day's allowance at the start no prescription can begin, whatever the path.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from app.schemas.case import load_case
from app.schemas.options import PlanOptions
from app.services.cases import problem_from_case
from planning.robot import forward_kinematics, rod_lengths_mm
from planning.schedule import FixatorSettings, graduation_day_use

EXAMPLES = Path(__file__).resolve().parents[2] / "examples"
DOCK = load_case(EXAMPLES / "docking_shortening.json")
PAPER = load_case(EXAMPLES / "paper_case.json")
DOCK_RATE = 1.0  # mm/day, the default


def test_a_graduation_no_day_can_turn_is_refused_naming_the_finest_that_can() -> None:
    (p,) = PlanOptions(schedule="fixator", graduation_mm=1.0).size_problems(DOCK)
    assert p["field"] == "graduation_mm" and p["value"] == 1.0
    assert 0.5 < p["limit"] < 1.0
    assert "fragment's rate" in p["message"] and "strut" in p["message"]
    # the default graduation, a higher rate, or the paper case (no fragment) pass
    assert PlanOptions(schedule="fixator").size_problems(DOCK) == []
    assert (
        PlanOptions(schedule="fixator", graduation_mm=1.0, rate_mm_per_day=2.0).size_problems(DOCK)
        == []
    )
    assert PlanOptions(schedule="fixator", graduation_mm=1.0).size_problems(PAPER) == []
    assert PlanOptions(schedule="robot", graduation_mm=1.0).size_problems(DOCK) == []


def test_the_figure_is_the_farthest_point_travel_of_one_graduation() -> None:
    """Checked against forward kinematics: turn each strut alone by a small step at the
    start and measure how far the fragment's farthest point moves."""
    problem = problem_from_case(DOCK)
    g = problem.scene.geometry
    start = problem.start
    use = graduation_day_use(problem.scene, start, FixatorSettings(graduation_mm=1.0))
    f = problem.scene.fragment
    assert f is not None
    # the fragment's rim points, near and far end (the farthest from the reference point)
    t = np.radians(np.arange(0.0, 360.0, 2.0))
    rim = np.stack([f.radius_mm * np.cos(t), f.radius_mm * np.sin(t), np.zeros_like(t)], 1)
    body = np.concatenate([rim, rim - [0.0, 0.0, f.length_mm]])
    q0 = rod_lengths_mm(g, start.position_mm, start.rotation)[0]
    h = 1e-3
    for i in range(6):
        q = q0.copy()
        q[i] += h
        fk = forward_kinematics(g, q[None], start.position_mm[None], start.rotation[None])
        moved = (fk.rotation[0] @ body.T).T + fk.position_mm[0]
        before = (start.rotation @ body.T).T + start.position_mm
        travel = float(np.max(np.linalg.norm(moved - before, axis=1))) / h  # mm per mm
        # the schedule's cost |dp| + rho |w| bounds every point's travel, and is within
        # (rho - r)/rho of the farthest rim point's: the per-strut use is at least it
        assert use.use[i] >= travel / DOCK_RATE - 1e-6
        assert use.use[i] <= 1.5 * travel / DOCK_RATE


@pytest.mark.parametrize("rate", [0.5, 1.0, 2.0])
def test_the_limit_it_names_is_where_one_graduation_fits(rate: float) -> None:
    problem = problem_from_case(DOCK)
    opts = PlanOptions(schedule="fixator", graduation_mm=2.0, rate_mm_per_day=rate)
    problems = opts.size_problems(DOCK)
    assert len(problems) == 1
    finest = problems[0]["limit"]
    at = graduation_day_use(
        problem.scene, problem.start, FixatorSettings(graduation_mm=finest, rate_mm_per_day=rate)
    )
    assert float(np.min(at.use)) == pytest.approx(1.0, abs=1e-5)


def test_the_goal_is_checked_too() -> None:
    """docking_shortening: one graduation fits a day at the start up to 0.943 mm, at the goal
    only up to 0.899 mm; 0.92 mm is refused naming the goal (the prescription, run anyway,
    stopped on day 6: "changes strut 3 by 0.92 mm, which alone moves the fragment about
    1.00 mm"). The check is necessary, not sufficient: 0.88 mm passes it."""
    (p,) = PlanOptions(schedule="fixator", graduation_mm=0.92).size_problems(DOCK)
    assert p["field"] == "graduation_mm" and "at the goal" in p["message"]
    assert 0.88 < p["limit"] < 0.92
    assert PlanOptions(schedule="fixator", graduation_mm=0.88).size_problems(DOCK) == []
    problem = problem_from_case(DOCK)
    at_start = graduation_day_use(problem.scene, problem.start, FixatorSettings(graduation_mm=0.92))
    assert float(np.min(at_start.use)) < 1.0  # the start alone would let it through
