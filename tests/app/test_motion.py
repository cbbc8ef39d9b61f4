"""app.services.motion: the smoothed/trajectory/certificate/schedule JSON."""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from motion_paths import detour, paper_problem

from app.services.motion import (
    MotionOptions,
    motion_json,
    motion_ok,
    write_schedule_csv,
)
from planning.trajectory import FitKind

PROBLEM = paper_problem()


@pytest.fixture(scope="module")
def robot_json() -> dict[str, Any]:
    pts, rots = detour(PROBLEM, 9.5)
    return motion_json(PROBLEM, pts, rots, MotionOptions(schedule="robot"))


def test_plan_json_keys_shapes_and_certificate(robot_json: dict[str, Any]) -> None:
    data = robot_json
    assert set(data) == {"smoothed", "trajectory", "certificate", "schedule"}
    json.dumps(data, allow_nan=False)  # strict JSON
    sm = data["smoothed"]
    assert np.asarray(sm["position_mm"]).shape[1] == 3
    assert np.asarray(sm["euler_deg"]).shape == np.asarray(sm["position_mm"]).shape
    assert sm["path_length_mm"] == pytest.approx(46.65, abs=0.01)
    tr = data["trajectory"]
    n = len(tr["t_s"])
    for key in ("rod_lengths_mm", "rod_velocities_mm_s", "rod_accelerations_mm_s2"):
        assert np.asarray(tr[key]).shape == (n, 6)
    for key in ("desired_position_mm", "fk_position_mm", "fk_euler_deg"):
        assert np.asarray(tr[key]).shape == (n, 3)
    assert tr["fk_max_deviation_mm"] <= 0.05
    assert tr["end_velocity_mm_s"] <= 1e-9 and tr["end_acceleration_mm_s2"] <= 1e-9
    dev = np.linalg.norm(
        np.asarray(tr["fk_position_mm"]) - np.asarray(tr["desired_position_mm"]), axis=1
    )
    assert dev.max() < 0.05  # the time-synchronised view agrees at the output samples
    assert tr["comparison"]["fit"] == "single"
    assert tr["comparison"]["fk_max_deviation_mm"] > tr["fk_max_deviation_mm"]
    cert = data["certificate"]
    assert cert["passed"] and cert["failed"] == []
    names = {c["name"] for c in cert["conditions"]}
    assert {
        "rod_length",
        "hinge_angle",
        "obstacle_clearance",
        "rod_rod_gap",
        "rod_velocity",
        "rod_acceleration",
        "fk_position_deviation",
        "condition_number",
    } <= names
    sched = data["schedule"]
    assert sched["usable"] and sched["kind"] == "robot"
    assert sched["t_s"][-1] == pytest.approx(tr["duration_s"])
    assert motion_ok(data)


def test_schedule_csv_is_written(robot_json: dict[str, Any], tmp_path: Path) -> None:
    out = tmp_path / "robot.csv"
    assert write_schedule_csv(robot_json, str(out))
    lines = out.read_text().splitlines()
    assert (
        lines[0].split(",")[:2] == ["t_s", "rod1_mm"]
        and len(lines) == len(robot_json["schedule"]["t_s"]) + 1
    )
    assert not write_schedule_csv(robot_json, None)


def test_uncertified_motion_is_not_presented_as_usable() -> None:
    pts, rots = detour(PROBLEM, 9.5)
    data = motion_json(
        PROBLEM, pts, rots, MotionOptions(schedule="robot", fit=FitKind.SINGLE, compare_fits=False)
    )
    assert not data["certificate"]["passed"]
    assert "fk_position_deviation" in data["certificate"]["failed"]
    assert data["schedule"]["usable"] is False and "t_s" not in data["schedule"]
    assert not motion_ok(data)


def test_fixator_schedule_json() -> None:
    pts, rots = detour(PROBLEM, 9.5)
    data = motion_json(PROBLEM, pts, rots, MotionOptions(schedule="fixator", compare_fits=False))
    sched = data["schedule"]
    assert sched["usable"] and sched["kind"] == "fixator"
    assert sched["flags"] == [] and sched["failure"] is None
    assert sched["max_day_travel_mm"] <= 1.0  # travel of every strut-by-strut state
    assert len(sched["rows"]) == sched["total_sessions"] + 1  # + the day-0 row
    assert sched["rows"][0]["day"] == 0 and sched["rows"][1]["order"]
    json.dumps(data, allow_nan=False)


def test_an_unusable_fixator_schedule_says_why() -> None:
    # e.g. a rate no single graduation move fits: the reason carries the schedule's own words
    pts, rots = detour(PROBLEM, 9.5)
    opts = MotionOptions(schedule="fixator", compare_fits=False, rate_mm_per_day=0.3)
    sched = motion_json(PROBLEM, pts, rots, opts)["schedule"]
    assert not sched["usable"]
    assert "no setting change fits the day's rate" in sched["reason"]
