"""``hexaplan plan --smooth --schedule ...``: the planned path becomes a certified motion."""

from __future__ import annotations

import csv
import json
from pathlib import Path

import numpy as np
import pytest

from app.cli import main

MOTION_KEYS = {"smoothed", "trajectory", "certificate", "schedule"}


def _plan(capsys: pytest.CaptureFixture[str], *args: str) -> tuple[int, dict]:  # type: ignore[type-arg]
    code = main(["plan", *args, "--json"])
    return code, json.loads(capsys.readouterr().out)


def test_paper_case_robot_motion_is_certified(
    paper_case_path: Path, capsys: pytest.CaptureFixture[str], tmp_path: Path
) -> None:
    out_csv = tmp_path / "robot.csv"
    code, data = _plan(
        capsys,
        str(paper_case_path),
        "--planner",
        "improved-rrt-star",
        "--seed",
        "0",
        "--smooth",
        "--schedule",
        "robot",
        "--schedule-csv",
        str(out_csv),
    )
    assert code == 0
    assert set(data) >= MOTION_KEYS
    assert data["certificate"]["passed"] is True
    traj = data["trajectory"]
    assert traj["usable"] is True and traj["fit"] == "piecewise"
    assert traj["fk_max_deviation_mm"] <= 0.05
    assert traj["end_velocity_mm_s"] <= 1e-9 and traj["end_acceleration_mm_s2"] <= 1e-9
    t = np.asarray(traj["t_s"])
    lengths = np.asarray(traj["rod_lengths_mm"])
    assert lengths.shape == (t.size, 6)
    assert np.all(np.diff(t) > 0) and t[0] == 0.0
    for key in ("rod_velocities_mm_s", "rod_accelerations_mm_s2"):
        assert np.asarray(traj[key]).shape == (t.size, 6)
    assert np.max(np.abs(traj["rod_velocities_mm_s"])) <= traj["v_max_mm_s"] + 1e-9
    assert np.max(np.abs(traj["rod_accelerations_mm_s2"])) <= traj["a_max_mm_s2"] + 1e-9
    fk = np.asarray(traj["fk_position_mm"])
    np.testing.assert_allclose(fk[0], [10, 10, 560], atol=1e-6)
    np.testing.assert_allclose(fk[-1], [0, 0, 600], atol=1e-6)
    sm = data["smoothed"]
    assert sm["path_length_mm"] >= 45.10678  # never shorter than the true optimum
    np.testing.assert_allclose(sm["position_mm"][0], [10, 10, 560])
    np.testing.assert_allclose(sm["position_mm"][-1], [0, 0, 600])
    # the paper's single polynomial is reported beside the default fit
    assert traj["comparison"]["fit"] == "single"
    assert traj["comparison"]["fk_max_deviation_mm"] > traj["fk_max_deviation_mm"]
    sched = data["schedule"]
    assert sched["usable"] is True and sched["kind"] == "robot"
    rows = list(csv.reader(out_csv.open()))
    assert len(rows) == len(sched["t_s"]) + 1
    # the CLI's atomic writer writes what the motion service's writer would
    from app.reports import schedule_csv_text
    from app.services.motion import write_schedule_csv

    assert write_schedule_csv(data, str(tmp_path / "service.csv"))
    assert out_csv.read_text() == (tmp_path / "service.csv").read_text()
    assert schedule_csv_text(sched) == out_csv.read_text()
    # the up-front size check uses a true lower bound of the duration (44.2 s here)
    from app.schemas.case import load_case
    from app.schemas.options import PlanOptions

    bound_s, rod, change_mm = PlanOptions().min_duration_s(load_case(paper_case_path))
    assert rod == 0 and change_mm == pytest.approx(84.43, abs=0.01)
    assert 40.0 < bound_s <= traj["duration_s"]


def test_paper_case_fixator_prescription(
    paper_case_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    code, data = _plan(
        capsys,
        str(paper_case_path),
        "--seed",
        "1",
        "--schedule",
        "fixator",
        "--rate-mm-per-day",
        "1",
    )
    assert code == 0
    # planned and smoothed with one graduation (0.5 mm) of extra clearance ...
    assert data["clearance_buffer_mm"] == 0.5
    assert data["smoothed"]["clearance_buffer_mm"] == 0.5
    sched = data["schedule"]
    assert sched["usable"] is True and sched["kind"] == "fixator"
    # ... so the rounded strut settings stay clear of the real keep-out sphere
    assert sched["state_worst_margins"]["obstacle_clearance"] >= 0.0
    units = sched["state_worst_margin_units"]  # every margin says its unit
    assert set(units) == set(sched["state_worst_margins"])
    assert units["obstacle_clearance"] == "mm" and units["hinge_angle"] == "deg"
    assert all(units.values())
    assert sched["total_days"] >= int(np.floor(data["smoothed"]["path_length_mm"]))
    assert sched["max_day_travel_mm"] <= 1.0 + 1e-9
    assert sched["flags"] == []
    days = [row["day"] for row in sched["rows"]]
    assert days[:2] == [0, 1] and days[-1] == sched["total_days"]  # day 0: start readings


def test_single_polynomial_option_is_not_certified_and_says_why(
    paper_case_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    code, data = _plan(capsys, str(paper_case_path), "--seed", "0", "--smooth", "--fit", "single")
    assert data["trajectory"]["fit"] == "single"
    if data["certificate"]["passed"]:
        pytest.fail("a single 7th-degree polynomial cannot follow this path within 0.1 mm")
    assert code == 1
    assert data["trajectory"]["usable"] is False
    assert "fk_position_deviation" in data["certificate"]["failed"]


def test_no_path_no_motion(paper_case_path: Path) -> None:
    # the CLI refuses an invalid goal up front (exit 2); the pipeline itself says why
    from dataclasses import replace

    from app.schemas.case import load_case
    from app.services.cases import problem_from_case
    from app.services.motion import MotionOptions
    from app.services.planning import plan_case_json
    from planning.pose import Pose

    problem = problem_from_case(load_case(paper_case_path))
    bad = replace(problem, goal=Pose.from_euler_deg([5.0, 5.0, 585.0], [0.0, 0.0, 0.0]))
    outcome = plan_case_json(bad, motion=MotionOptions(schedule="robot"))
    data = outcome.data
    assert outcome.ok is False
    assert data["status"] == "invalid_goal"
    assert data["trajectory"] is None and data["schedule"] is None
    assert data["certificate"]["passed"] is False
    assert "invalid_goal" in data["certificate"]["reason"]


def test_start_equal_goal_is_an_error_result_not_a_traceback(
    tmp_path: Path, paper_case_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    case = json.loads(paper_case_path.read_text())
    case["start"] = case["goal"]
    path = tmp_path / "same.json"
    path.write_text(json.dumps(case))
    code, data = _plan(capsys, str(path), "--smooth", "--schedule", "robot")
    assert code == 1
    assert data["certificate"]["passed"] is False
    assert "no motion could be made" in data["certificate"]["reason"]
    assert data["trajectory"] is None and data["schedule"] is None
