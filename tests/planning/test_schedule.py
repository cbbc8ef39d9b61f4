"""Robot time series and the fixator's day-by-day prescription (rate guarantee after rounding)."""

from __future__ import annotations

import json

import numpy as np
import pytest
from motion_paths import detour, paper_problem

from planning.certify import scene_state_margins
from planning.errors import InvalidInputError
from planning.robot import forward_kinematics, rod_lengths_mm
from planning.schedule import FixatorSettings, fixator_schedule, robot_schedule
from planning.smoothing import SmoothPath, smooth_path
from planning.trajectory import fit_trajectory

PROBLEM = paper_problem()
MARGINS = scene_state_margins(PROBLEM.scene)


@pytest.fixture(scope="module")
def path() -> SmoothPath:
    pts, rots = detour(PROBLEM, 9.5)
    return smooth_path(PROBLEM.start, PROBLEM.goal, pts, rots, MARGINS).path


def test_robot_schedule_samples_at_the_rate_and_ends_at_tf(path: SmoothPath) -> None:
    d = path.dense(0.1)
    u, pos, rot = path.at_arc_length(np.linspace(0, 1, 120))
    traj = fit_trajectory(
        np.interp(u, d.u, d.s_pose_mm), rod_lengths_mm(PROBLEM.scene.geometry, pos, rot)
    )
    sch = robot_schedule(traj, 4.0)
    assert sch.t_s[0] == 0.0 and sch.t_s[-1] == traj.duration_s
    assert np.allclose(np.diff(sch.t_s[:-1]), 0.25)
    assert np.allclose(sch.rod_lengths_mm, traj.evaluate(sch.t_s))
    assert np.max(np.abs(sch.rod_velocities_mm_s[[0, -1]])) <= 1e-9
    csv = sch.to_csv().splitlines()
    assert csv[0].startswith("t_s,rod1_mm") and len(csv) == len(sch.t_s) + 1
    js = sch.as_dict()
    assert np.asarray(js["rod_lengths_mm"]).shape == (len(sch.t_s), 6)
    with pytest.raises(InvalidInputError):
        robot_schedule(traj, 0.0)


def _recheck(schedule, rate_mm: float, k: int) -> None:  # type: ignore[no-untyped-def]
    """Independent re-verification: FK of every prescribed move strut by strut, in order;
    the day's summed reference-point travel (intermediate states included) <= rate."""
    g = PROBLEM.scene.geometry
    q = schedule.start_strut_lengths_mm.copy()
    prev_p, prev_r = PROBLEM.start.position_mm, PROBLEM.start.rotation
    travel: dict[int, float] = {}
    for st in schedule.sessions:
        for mv in st.moves:
            q[mv.strut - 1] = mv.reading_mm
            fk = forward_kinematics(g, q, prev_p, prev_r)
            assert fk.converged[0]
            step = float(np.linalg.norm(fk.position_mm[0] - prev_p))
            travel[st.day] = travel.get(st.day, 0.0) + step
            prev_p, prev_r = fk.position_mm[0], fk.rotation[0]
        assert np.allclose(prev_p, st.position_mm, atol=1e-6)
        assert np.allclose(q, st.readings_mm)
    # chords between checked states never exceed the reported (path-length) travel
    assert max(travel.values()) <= max(schedule.day_travel_mm) + 1e-9 <= rate_mm + 1e-9
    assert max(st.session for st in schedule.sessions) <= k


@pytest.mark.parametrize(("k", "graduation"), [(4, 0.5), (2, 1.0)])
def test_fixator_never_exceeds_the_rate(path: SmoothPath, k: int, graduation: float) -> None:
    cfg = FixatorSettings(adjustments_per_day=k, graduation_mm=graduation)
    sch = fixator_schedule(PROBLEM.scene, path, cfg)
    assert sch.passed, (sch.notes, sch.failure, sch.state_worst_margins)
    assert sch.max_day_travel_mm <= 1.0 and sch.max_day_rotation_deg <= 1.0
    assert sch.worst_clearance_mm >= 0.0
    _recheck(sch, 1.0, k)
    for st in sch.sessions:  # every strut turned is set to the scale; the others keep theirs
        moved = np.array([mv.reading_mm for mv in st.moves])
        assert np.allclose(moved / graduation, np.round(moved / graduation))
    goal_len = rod_lengths_mm(
        PROBLEM.scene.geometry, PROBLEM.goal.position_mm, PROBLEM.goal.rotation
    )[0]
    assert np.allclose(sch.sessions[-1].readings_mm, np.round(goal_len / graduation) * graduation)
    # a 46.65 mm path at 1 mm/day cannot take fewer than 47 days
    assert sch.total_days >= 47


def test_fixator_paper_case_golden(path: SmoothPath) -> None:
    sch = fixator_schedule(PROBLEM.scene, path)
    assert sch.passed and not sch.flags and sch.failure is None
    assert sch.total_days == 237 and len(sch.sessions) == 237
    assert sch.final_position_error_mm == pytest.approx(0.2045, abs=1e-3)  # 0.5 mm rounding
    assert not sch.final_error_flagged
    _recheck(sch, 1.0, 1)
    # worst certified clearance over every single-strut move (its between-samples bound follows
    # the certificate: 1.304 with one body radius for every rate, 1.312 with per-part rates)
    assert sch.worst_clearance_mm == pytest.approx(1.312, abs=2e-3)
    rows = sch.to_csv().splitlines()
    assert rows[0].startswith("day,session,order,strut1_mm") and len(rows) == len(sch.sessions) + 2
    day0 = rows[1].split(",")
    assert day0[:3] == ["0", "0", ""] and float(day0[3]) == pytest.approx(607.3918)
    first = rows[2].split(",")
    assert first[0] == "1" and first[2] == sch.sessions[0].order_text
    assert sorted(int(x) for x in first[2].split("-")) == sorted(sch.sessions[0].order)
    js = sch.as_dict()
    assert js["total_days"] == 237 and len(js["rows"]) == 238  # type: ignore[arg-type]
    assert js["rows"][0]["day"] == 0  # type: ignore[index]
    assert len(js["day_travel_mm"]) == 237  # type: ignore[arg-type]
    assert js["max_day_travel_mm"] == pytest.approx(max(js["day_travel_mm"]), abs=1e-4)  # type: ignore[arg-type]
    json.dumps(js, allow_nan=False)


def test_previous_call_form_still_checks_strut_by_strut(path: SmoothPath) -> None:
    """``fixator_schedule(geometry, path, margins, settings)`` (app/services/motion.py)."""
    cfg = FixatorSettings(graduation_mm=1.0, adjustments_per_day=2)
    old = fixator_schedule(PROBLEM.scene.geometry, path, MARGINS, cfg)
    new = fixator_schedule(PROBLEM.scene, path, cfg)
    assert old.as_dict() == new.as_dict()
    with pytest.raises(InvalidInputError, match="needs the Scene"):
        fixator_schedule(PROBLEM.scene.geometry, path, lambda p, r: {}, cfg)


def test_fixator_settings_are_bounded() -> None:
    with pytest.raises(InvalidInputError, match="adjustments_per_day"):
        FixatorSettings(adjustments_per_day=5)
    with pytest.raises(InvalidInputError, match="rate_mm_per_day"):
        FixatorSettings(rate_mm_per_day=0.0)
    with pytest.raises(InvalidInputError, match="graduation_mm"):
        FixatorSettings(graduation_mm=-0.5)
