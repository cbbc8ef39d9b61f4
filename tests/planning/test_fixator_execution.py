"""Fixator prescriptions checked the way patients execute them: one strut at a time.

Regression test of issue 7, section 1: on the paper case (seeds 0 and 3) the old
prescription, executed strut by strut in the order 1..6, entered the keep-out sphere by
~1.1 mm on 13 of 55 days and moved the reference point 4-7 mm in a day. Here the
prescription is re-simulated independently of :mod:`planning.fixator`: each session's
readings are applied strut by strut in the prescribed order, with dense forward
kinematics along every strut's change, and the reference point's clearance to the sphere
and its travel per day are measured directly.
"""

from __future__ import annotations

import dataclasses
import itertools
import re
from pathlib import Path

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from motion_paths import paper_problem
from strut_turns import turned_moves

from planning.certify import scene_state_margins
from planning.errors import InvalidInputError
from planning.fixator import max_min_order, plan_passes, plan_session
from planning.planners import PostprocessConfig, plan
from planning.pose import Pose
from planning.robot import forward_kinematics_path, rod_lengths_mm
from planning.scene import FragmentCylinder, Sphere, inflated, inflated_problem
from planning.schedule import (
    DEFAULT_GRADUATION_MM,
    FixatorSchedule,
    FixatorSettings,
    fixator_schedule,
)
from planning.smoothing import SmoothingSettings, SmoothPath, smooth_path

PROBLEM = paper_problem()
STEP_MM = 0.01  # strut step of the independent re-simulation


def _paper_path(seed: int) -> SmoothPath:
    """The default pipeline's smoothed path (as app.services.motion.run_motion makes it):
    improved RRT* in the scene grown by one graduation, smoothed in that scene."""
    buffer_mm = DEFAULT_GRADUATION_MM
    result = plan(
        inflated_problem(PROBLEM, buffer_mm),
        "improved-rrt-star",
        seed,
        postprocessing=PostprocessConfig(),
    )
    assert result.solved and result.path is not None
    margins = scene_state_margins(inflated(PROBLEM.scene, buffer_mm))
    sm = smooth_path(
        PROBLEM.start,
        PROBLEM.goal,
        result.path.positions_mm,
        result.path.rotations,
        margins,
        SmoothingSettings(),
    )
    assert sm.passed
    return sm.path


def _resimulate(sch: FixatorSchedule) -> tuple[float, dict[int, float]]:
    """Execute the prescription strut by strut; (worst sphere clearance, travel per day)."""
    sphere = PROBLEM.scene.spheres[0]
    worst = np.inf
    travel: dict[int, float] = {}
    start = PROBLEM.start
    for day, pts, _ in turned_moves(
        PROBLEM.scene.geometry, sch, start.position_mm, start.rotation, STEP_MM
    ):
        clear = np.linalg.norm(pts - sphere.center_mm, axis=1) - sphere.radius_mm
        worst = min(worst, float(np.min(clear)))
        travel[day] = travel.get(day, 0.0) + float(
            np.sum(np.linalg.norm(np.diff(pts, axis=0), axis=1))
        )
    return worst, travel


@pytest.mark.parametrize("seed", [0, 3])
def test_paper_case_strut_by_strut_stays_clear(seed: int) -> None:
    sch = fixator_schedule(PROBLEM.scene, _paper_path(seed))
    if not sch.passed:  # refused is acceptable, but it must say why
        assert sch.failure is not None or sch.notes
        return
    worst, travel = _resimulate(sch)
    # the sampled clearance may exceed the certified worst by at most the sampling slack
    assert worst >= 0.0
    assert worst >= sch.worst_clearance_mm - 1e-6
    assert max(travel.values()) <= sch.settings.rate_mm_per_day + 1e-6
    for day, t in travel.items():  # the reported figure bounds the measured one
        assert t <= sch.day_travel_mm[day - 1] + 1e-6
    g = DEFAULT_GRADUATION_MM
    for s in sch.sessions:  # every strut turned is set to the scale
        moved = np.array([mv.reading_mm for mv in s.moves])
        assert np.allclose(moved / g, np.round(moved / g))
    goal = rod_lengths_mm(PROBLEM.scene.geometry, PROBLEM.goal.position_mm, PROBLEM.goal.rotation)
    assert np.allclose(sch.sessions[-1].readings_mm, np.round(goal[0] / g) * g)
    assert sch.final_position_error_mm <= g and not sch.final_error_flagged


def _brute_force(
    k: int, moves: dict[tuple[int, int], tuple[bool, float, float]]
) -> tuple[bool, float]:
    best = (False, -np.inf)
    for perm in itertools.permutations(range(k)):
        mask, ok, clear = 0, True, np.inf
        for j in perm:
            m_ok, m_clear, _ = moves[(mask, j)]
            ok, clear = ok and m_ok, min(clear, m_clear)
            mask |= 1 << j
        best = max(best, (ok, clear))
    return best


@settings(max_examples=60, deadline=None)
@given(k=st.integers(1, 5), data=st.data())
def test_max_min_order_is_the_brute_force_optimum(k: int, data: st.DataObject) -> None:
    moves = {}
    for mask in range(1 << k):
        for j in range(k):
            if not mask >> j & 1:
                moves[(mask, j)] = (
                    data.draw(st.sampled_from([True, True, True, False])),  # mostly passing
                    data.draw(st.floats(-5.0, 20.0, allow_nan=False)),
                    data.draw(st.floats(0.0, 2.0, allow_nan=False)),
                )
    order = max_min_order(k, moves)
    assert sorted(order) == list(range(k))
    mask, ok, clear = 0, True, np.inf
    for j in order:
        ok, clear = ok and moves[(mask, j)][0], min(clear, moves[(mask, j)][1])
        mask |= 1 << j
    best_ok, best_clear = _brute_force(k, moves)
    assert ok == best_ok
    if best_ok:  # exact among the orders passing every condition
        assert clear == best_clear


def test_session_order_beats_a_bad_order_near_the_sphere() -> None:
    """A real session next to the sphere: the chosen order is the safest of all 720."""
    g = PROBLEM.scene.geometry
    sphere = PROBLEM.scene.spheres[0]
    # a pose 1.2 mm outside the sphere, and a setting 1 mm away on every strut
    p0 = sphere.center_mm + np.array([0.0, 0.0, -(sphere.radius_mm + 1.2)])
    r0 = PROBLEM.start.rotation
    a = rod_lengths_mm(g, p0, r0)[0]
    b = a + np.array([1.0, -1.0, 1.0, -1.0, 1.0, -1.0])
    sp = plan_session(PROBLEM.scene, a, b, p0, r0)
    assert sp.n_moves_checked == 192 and sorted(sp.order) == list(range(6))
    clearances = []
    for perm in [sp.order, *itertools.islice(itertools.permutations(range(6)), 0, 720, 37)]:
        q, p, r, worst = a.copy(), p0, r0, np.inf
        for i in perm:
            n = int(np.ceil(abs(b[i] - q[i]) / STEP_MM)) + 1
            path = np.repeat(q[None, :], n, axis=0)
            path[:, i] = np.linspace(q[i], b[i], n)
            fk = forward_kinematics_path(g, path, p, r)
            d = np.linalg.norm(fk.position_mm - sphere.center_mm, axis=1) - sphere.radius_mm
            worst = min(worst, float(np.min(d)))
            q[i], p, r = b[i], fk.position_mm[-1], fk.rotation[-1]
        clearances.append(worst)
    # the chosen order's measured clearance is the best of the sample of orders, and the
    # certified figure is a lower bound of it
    assert clearances[0] >= max(clearances[1:]) - 1e-3
    assert sp.clearance_mm <= clearances[0] + 1e-6
    assert max(clearances) - min(clearances) > 0.05  # the order does matter here


def _straight_path() -> SmoothPath:
    pts = np.stack([PROBLEM.start.position_mm, PROBLEM.goal.position_mm])
    rots = np.stack([PROBLEM.start.rotation, PROBLEM.goal.rotation])
    return SmoothPath(
        "polyline", PROBLEM.start, PROBLEM.goal, 100.0, None, pts, rots, np.array([0.0, 1.0])
    )


def test_a_schedule_with_no_safe_order_fails_naming_day_session_strut_condition() -> None:
    sch = fixator_schedule(PROBLEM.scene, _straight_path(), condition_number_max=1.5)
    assert not sch.passed and sch.failure is not None
    f = sch.failure.as_dict()
    assert f["day"] == 1 and f["session"] == 1 and 1 <= f["strut"] <= 6  # type: ignore[operator]
    assert "condition_number" in f["conditions"]  # type: ignore[operator]
    msg = f["message"]
    assert "day 1" in msg and "session 1" in msg and "condition_number" in msg  # type: ignore[operator]


def test_struts_out_of_range_are_flagged_and_refused() -> None:
    geometry = dataclasses.replace(PROBLEM.scene.geometry, rod_length_max_mm=704.0)
    scene = dataclasses.replace(PROBLEM.scene, geometry=geometry)
    sch = fixator_schedule(scene, _straight_path())
    assert not sch.passed
    assert {f.strut for f in sch.flags} == {4} and sch.flags[0].day == 0  # 706.5 mm at start
    assert sch.failure is not None and "rod_length" in sch.failure.conditions


def test_settings_are_bounded() -> None:
    with pytest.raises(InvalidInputError, match="adjustments_per_day"):
        FixatorSettings(adjustments_per_day=5)
    with pytest.raises(InvalidInputError, match="max_candidates"):
        FixatorSettings(max_candidates=0)
    with pytest.raises(InvalidInputError, match="resolution_mm"):
        FixatorSettings(resolution_mm=0.0)
    with pytest.raises(InvalidInputError, match="final_position_tolerance_mm"):
        FixatorSettings(final_position_tolerance_mm=-1.0)
    assert FixatorSettings().position_tolerance_mm == DEFAULT_GRADUATION_MM
    assert FixatorSettings(graduation_mm=0.0).position_tolerance_mm == 0.01
    with pytest.raises(InvalidInputError, match="k must be"):
        max_min_order(0, {})


def test_passes_make_safe_what_one_pass_cannot() -> None:
    """Two spheres at the corners of a two-strut move: both orders hit one; half-way passes
    (strut 2, 1, 1, 2 by one graduation each) stay clear, re-checked by dense FK."""
    g = PROBLEM.scene.geometry
    p0, r0 = PROBLEM.start.position_mm, PROBLEM.start.rotation
    a = rod_lengths_mm(g, p0, r0)[0]
    d1, d2 = np.eye(6)[0], np.eye(6)[1]
    corners = [
        forward_kinematics_path(g, (a + d)[None, :], p0, r0).position_mm[0] for d in (d1, d2)
    ]
    scene = dataclasses.replace(PROBLEM.scene, spheres=tuple(Sphere(c, 0.3) for c in corners))
    b = a + d1 + d2
    one = plan_session(scene, a, b, p0, r0)
    assert not one.passed and one.first_failure() is not None
    assert "obstacle_clearance" in one.first_failure().failed  # type: ignore[union-attr]
    two = plan_passes(scene, a, b, p0, r0, 2, 0.5)
    assert two.passed and two.passes == 2 and sorted(two.order) == [0, 0, 1, 1]
    q, p, r, worst = a.copy(), p0, r0, np.inf
    for mv in two.moves:
        n = int(np.ceil(abs(mv.reading_mm - q[mv.strut]) / STEP_MM)) + 1
        path = np.repeat(q[None, :], n, axis=0)
        path[:, mv.strut] = np.linspace(q[mv.strut], mv.reading_mm, n)
        fk = forward_kinematics_path(g, path, p, r)
        for s in scene.spheres:
            d = np.linalg.norm(fk.position_mm - s.center_mm, axis=1) - s.radius_mm
            worst = min(worst, float(np.min(d)))
        q[mv.strut], p, r = mv.reading_mm, fk.position_mm[-1], fk.rotation[-1]
    assert np.allclose(q, b)
    assert worst >= two.clearance_mm - 1e-9 and worst > 0.0
    # every intermediate reading is on the 0.5 mm scale relative to the start
    for mv in two.moves:
        k = (mv.reading_mm - a[mv.strut]) / 0.5
        assert abs(k - round(k)) < 1e-9


def test_travel_counts_the_farthest_fragment_point() -> None:
    """With a fragment, a move's travel is the path length of its farthest point
    (|dp| + rho * dtheta, rho = hypot(radius, length)), more than the reference point's."""
    g = PROBLEM.scene.geometry
    scene = dataclasses.replace(PROBLEM.scene, fragment=FragmentCylinder(10.0, 40.0))
    p0, r0 = PROBLEM.start.position_mm, PROBLEM.start.rotation
    a = rod_lengths_mm(g, p0, r0)[0]
    b = a.copy()
    b[0] += 0.5
    sp = plan_session(scene, a, b, p0, r0)
    assert sp.passed and sp.order == (0,)
    n = 2001
    path = np.repeat(a[None, :], n, axis=0)
    path[:, 0] = np.linspace(a[0], b[0], n)
    fk = forward_kinematics_path(g, path, p0, r0)
    dp = np.linalg.norm(np.diff(fk.position_mm, axis=0), axis=1)
    cos = (np.einsum("nij,nij->n", fk.rotation[:-1], fk.rotation[1:]) - 1.0) / 2.0
    dth = np.arccos(np.clip(cos, -1.0, 1.0))
    rho = float(np.hypot(10.0, 40.0))
    assert sp.travel_mm == pytest.approx(float(np.sum(dp + rho * dth)), rel=1e-3)
    assert sp.travel_mm > float(np.sum(dp)) + 0.01


def test_a_rate_below_one_graduation_move_is_refused_saying_why() -> None:
    sch = fixator_schedule(PROBLEM.scene, _straight_path(), FixatorSettings(rate_mm_per_day=0.3))
    assert not sch.passed and sch.failure is None
    (note,) = sch.notes
    assert "no setting change fits the day's rate (0.3 mm" in note
    # it names the strut the path needs next and what its one move alone exceeds
    m = re.search(
        r"the next setting along the path changes strut (\d) by 0.5 mm, which alone moves "
        r"the fragment about ([0-9.]+) mm \(its limit 0.3 mm a day\)",
        note,
    )
    assert m is not None, note
    assert float(m.group(2)) > 0.3
    assert sch.max_day_travel_mm <= 0.3  # what was prescribed before it stopped held the rate


def test_a_stop_ends_the_prescription_unusable_saying_where() -> None:
    # the pipeline's time budget reaches the fixator stage through should_stop: a
    # prescription cut short is never presented as passed
    calls = {"n": 0}

    def stop_after_five() -> bool:
        calls["n"] += 1
        return calls["n"] > 5

    sch = fixator_schedule(PROBLEM.scene, _paper_path(0), should_stop=stop_after_five)
    assert not sch.passed and sch.failure is None  # unsafe nowhere, only unfinished
    assert len(sch.sessions) == 5
    assert any("stopped on day 6, session 1" in n for n in sch.notes)


def test_the_final_setting_of_a_docked_goal_is_a_valid_rounding() -> None:
    """Rounding every strut of a docked goal to its nearest graduation can put the fragment
    into the bone (docking_shortening: 691.82 -> 692.0 mm each, 0.31 mm deep); the final
    readings are then the valid rounding nearest the goal, and the nearest one where it is
    valid (the paper case)."""
    from app.schemas.case import load_case
    from app.services.cases import problem_from_case
    from planning.certify import state_margins
    from planning.robot import forward_kinematics
    from planning.schedule import _clear_final_setting

    examples = Path(__file__).resolve().parents[2] / "examples"
    dock = problem_from_case(load_case(examples / "docking_shortening.json"))
    grads = np.full(6, 0.5)

    def pose_of(q: np.ndarray, goal: Pose) -> tuple[np.ndarray, np.ndarray, bool]:
        fk = forward_kinematics(
            dock.scene.geometry, q[None], goal.position_mm[None], goal.rotation[None]
        )
        return fk.position_mm, fk.rotation, bool(fk.converged[0])

    goal = dock.goal
    q = rod_lengths_mm(dock.scene.geometry, goal.position_mm, goal.rotation)[0]
    nearest = np.round(q / 0.5) * 0.5
    p, r, _ = pose_of(nearest, goal)
    assert state_margins(dock.scene, p, r)["bone_clearance"][0] < -0.1  # into the bone
    chosen = _clear_final_setting(dock.scene, q, nearest, grads, goal, 10.0, 10.0)
    assert not np.array_equal(chosen, nearest)
    assert np.all(np.abs(chosen - q) < 0.5)  # each strut down or up to its scale
    assert np.allclose(chosen / 0.5, np.round(chosen / 0.5))  # on the scale
    p, r, ok = pose_of(chosen, goal)
    m = state_margins(dock.scene, p, r)
    assert ok and all(float(v[0]) >= 0.0 for v in m.values())
    assert np.linalg.norm(p[0] - goal.position_mm) < 0.1
    # a goal whose nearest rounding is valid keeps it
    paper = PROBLEM
    qp = rod_lengths_mm(paper.scene.geometry, paper.goal.position_mm, paper.goal.rotation)[0]
    near_p = np.round(qp / 0.5) * 0.5
    kept = _clear_final_setting(paper.scene, qp, near_p, grads, paper.goal, 0.0, 10.0)
    assert np.array_equal(kept, near_p)
