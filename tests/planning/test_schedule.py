"""Robot time series and the fixator's day-by-day prescription (rate guarantee after rounding)."""

from __future__ import annotations

import dataclasses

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
    """Independent re-verification: FK of every prescribed setting, daily travel <= rate."""
    g = PROBLEM.scene.geometry
    prev_p, prev_r = PROBLEM.start.position_mm, PROBLEM.start.rotation
    travel: dict[int, float] = {}
    for st in schedule.steps:
        fk = forward_kinematics(g, st.strut_lengths_mm, prev_p, prev_r)
        assert fk.converged[0]
        assert np.allclose(fk.position_mm[0], st.position_mm, atol=1e-6)
        travel[st.day] = travel.get(st.day, 0.0) + float(np.linalg.norm(fk.position_mm[0] - prev_p))
        prev_p, prev_r = fk.position_mm[0], fk.rotation[0]
    assert max(travel.values()) <= rate_mm + 1e-9
    assert max(st.adjustment for st in schedule.steps) <= k


@pytest.mark.parametrize(("k", "graduation"), [(1, 0.5), (4, 0.5), (2, 1.0), (1, 0.0)])
def test_fixator_never_exceeds_the_rate(path: SmoothPath, k: int, graduation: float) -> None:
    cfg = FixatorSettings(adjustments_per_day=k, graduation_mm=graduation)
    sch = fixator_schedule(PROBLEM.scene.geometry, path, MARGINS, cfg)
    assert sch.passed, (sch.notes, sch.state_worst_margins)
    assert sch.max_day_travel_mm <= 1.0 and sch.max_day_net_mm <= sch.max_day_travel_mm + 1e-12
    _recheck(sch, 1.0, k)
    if graduation > 0:
        for st in sch.steps:
            assert np.allclose(
                st.strut_lengths_mm / graduation, np.round(st.strut_lengths_mm / graduation)
            )
    goal_len = rod_lengths_mm(
        PROBLEM.scene.geometry, PROBLEM.goal.position_mm, PROBLEM.goal.rotation
    )[0]
    expect_final = np.round(goal_len / graduation) * graduation if graduation else goal_len
    assert np.allclose(sch.steps[-1].strut_lengths_mm, expect_final)
    # a 46.65 mm path at 1 mm/day cannot take fewer than 47 days
    assert sch.total_days >= 47


def test_fixator_paper_case_golden(path: SmoothPath) -> None:
    sch = fixator_schedule(PROBLEM.scene.geometry, path, MARGINS)
    assert sch.total_days == 54
    assert not sch.flags
    assert sch.final_position_error_mm == pytest.approx(0.2045, abs=1e-3)  # 0.5 mm rounding
    rows = sch.to_csv().splitlines()
    assert rows[0].startswith("day,adjustment,strut1_mm") and len(rows) == len(sch.steps) + 2
    js = sch.as_dict()
    assert js["total_days"] == 54 and len(js["rows"]) == 54  # type: ignore[arg-type]


def test_struts_out_of_range_are_flagged_with_the_day(path: SmoothPath) -> None:
    geometry = dataclasses.replace(PROBLEM.scene.geometry, rod_length_max_mm=704.0)
    sch = fixator_schedule(geometry, path, MARGINS)
    assert sch.flags and not sch.passed
    assert {f.strut for f in sch.flags} == {4}  # strut 4 starts at 706.5 mm
    assert all(f.kind == "above_max" and f.length_mm > 704.0 for f in sch.flags)
    days = sorted({f.day for f in sch.flags})
    assert days[0] == 1
    assert "day 1" in sch.flags[0].as_dict()["message"]  # type: ignore[operator]


def test_fixator_settings_are_bounded() -> None:
    with pytest.raises(InvalidInputError, match="adjustments_per_day"):
        FixatorSettings(adjustments_per_day=5)
    with pytest.raises(InvalidInputError, match="rate_mm_per_day"):
        FixatorSettings(rate_mm_per_day=0.0)
    with pytest.raises(InvalidInputError, match="graduation_mm"):
        FixatorSettings(graduation_mm=-0.5)
