"""A manual fixator docks a fragment onto the bone, checked the way it is turned.

Near a docked goal the settings on the strut scale are either just clear of the bone or in
it, and one strut's turn tilts the fragment: the readings nearest the goal may have no
neighbour from which a single turn reaches them safely (docking_shortening, default
options: every seed was refused, "turning strut 6 violates bone_clearance -0.084"). The
prescription then ends at the nearest setting within the final tolerance that single-strut
turns do reach (planning.schedule._endgame).

The prescriptions here are re-simulated independently of planning.fixator and of the
planner's and certificate's geometry: every strut's change in 0.01 mm steps by Newton
forward kinematics, the fragment's near end face sampled (rim and disc) and each point's
signed distance to the bone's capped cylinder in closed form.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from strut_turns import turned_moves

from app.reports import prescription_text
from app.schemas.case import load_case
from app.services.cases import problem_from_case
from planning.pipeline import MotionSettings, PipelineSettings, run_pipeline
from planning.robot import rod_lengths_mm
from planning.scene import PlanningProblem
from planning.schedule import FixatorSchedule

EXAMPLES = Path(__file__).resolve().parents[2] / "examples"
STEP_MM = 0.01  # strut step of the re-simulation
CONTACT_TOLERANCE_MM = 1e-6  # contact within this counts as clear (README, certificate)
SAMPLING_SLACK_MM = 2e-3  # rim points 0.5 deg apart on r 11 mm: sagitta 1e-4; the
# steps: 0.01 mm of strut moves a fragment point < 0.02 mm, a point's distance by less


def _face_points(r_mm: float) -> np.ndarray:
    """Points of a disc of radius ``r_mm`` in its own frame (z = 0): rim every 0.5 deg
    and three inner circles."""
    t = np.radians(np.arange(0.0, 360.0, 0.5))
    rings = [r_mm * f for f in (1.0, 0.75, 0.5, 0.25)]
    pts = [np.stack([rr * np.cos(t), rr * np.sin(t), np.zeros_like(t)], 1) for rr in rings]
    return np.concatenate([*pts, np.zeros((1, 3))])


def _bone_signed_distance_mm(x: np.ndarray, problem: PlanningProblem) -> np.ndarray:
    """Signed distance (mm, < 0 inside) of points ``(..., 3)`` to the bone's capped
    cylinder, closed form."""
    b = problem.scene.bone
    assert b is not None
    radial = np.linalg.norm(x[..., :2] - np.asarray(b.center_xy_mm), axis=-1) - b.radius_mm
    mid, half = 0.5 * (b.z_min_mm + b.z_max_mm), 0.5 * (b.z_max_mm - b.z_min_mm)
    axial = np.abs(x[..., 2] - mid) - half
    outside = np.hypot(np.maximum(radial, 0.0), np.maximum(axial, 0.0))
    return np.asarray(outside + np.minimum(np.maximum(radial, axial), 0.0))


def _resimulate(sch: FixatorSchedule, problem: PlanningProblem) -> tuple[float, dict[int, float]]:
    """Turn the prescription strut by strut: (least bone distance of the fragment's near
    face, travel of the reference point per day)."""
    g = problem.scene.geometry
    f = problem.scene.fragment
    assert f is not None
    face = _face_points(f.radius_mm)
    worst = np.inf
    travel: dict[int, float] = {}
    start = problem.start
    for day, pts, rot in turned_moves(g, sch, start.position_mm, start.rotation, STEP_MM):
        # the near end face at the reference point, normal the fragment's axis
        world = pts[1:, None, :] + np.einsum("nij,kj->nki", rot, face)
        worst = min(worst, float(np.min(_bone_signed_distance_mm(world, problem))))
        travel[day] = travel.get(day, 0.0) + float(
            np.sum(np.linalg.norm(np.diff(pts, axis=0), axis=1))
        )
    return worst, travel


@pytest.fixture(scope="module")
def docking() -> tuple[PlanningProblem, FixatorSchedule, float]:
    problem = problem_from_case(load_case(EXAMPLES / "docking_shortening.json"))
    result = run_pipeline(problem, PipelineSettings(motion=MotionSettings(schedule="fixator")), 0)
    assert result.motion is not None and result.motion.fixator is not None
    return problem, result.motion.fixator, result.motion.settings.graduation_mm


def test_docking_with_a_manual_fixator_is_prescribed_and_stays_out_of_the_bone(
    docking: tuple[PlanningProblem, FixatorSchedule, float],
) -> None:
    problem, sch, grad = docking
    assert sch.passed and sch.failure is None and not sch.notes
    worst, travel = _resimulate(sch, problem)
    assert worst >= -CONTACT_TOLERANCE_MM - SAMPLING_SLACK_MM
    assert max(travel.values()) <= sch.settings.rate_mm_per_day + 1e-6
    for s in sch.sessions:  # every strut turned is set to the scale
        moved = np.array([mv.reading_mm for mv in s.moves])
        assert np.allclose(moved / grad, np.round(moved / grad))
    # it ends within the final tolerance of the goal, where it says
    last = sch.sessions[-1]
    assert np.linalg.norm(last.position_mm - problem.goal.position_mm) <= grad + 1e-9
    assert sch.final_position_error_mm <= grad and not sch.final_error_flagged


def test_the_end_the_search_chose_is_said_and_is_not_the_unreachable_rounding(
    docking: tuple[PlanningProblem, FixatorSchedule, float],
) -> None:
    problem, sch, grad = docking
    note = sch.as_dict()["final_readings_note"]
    assert isinstance(note, str) and "cannot be reached by single-strut turns" in note
    goal = rod_lengths_mm(problem.scene.geometry, problem.goal.position_mm, problem.goal.rotation)
    final = sch.sessions[-1].readings_mm
    assert np.all(np.abs(final - goal[0]) < grad)  # each strut down or up to its scale
    assert f"{sch.final_position_error_mm:.3f} mm" in note
    # the nearest valid rounding it names is not where the prescription ends
    named = note.split("goal (")[1].split(" mm)")[0]
    assert not np.allclose([float(x) for x in named.split("-")], final)
    # the clinician reads it under the printed prescription
    view = prescription_text({**sch.as_dict(), "usable": True}) or ""
    assert f"Final readings: {note}." in view
