"""A fixator case in clinical terms end to end: structures at risk, strut sizes, start date
and strut colours in the case JSON; dated rows, swaps, colours and the limit that set the
duration in the prescription JSON and CSV (the CLI's and the API's shared services)."""

from __future__ import annotations

import copy
import csv
import datetime
import io
from typing import Any

import numpy as np
import pytest

from app.reports import prescription_text, schedule_csv_text
from app.schemas.case import CaseValidationError, validate_case
from app.services.cases import problem_from_case
from app.services.motion import MotionOptions, motion_result_json, run_motion
from planning.pose import interpolate

CASE: dict[str, Any] = {
    "name": "tibial lengthening",
    "start": {"position_mm": [1.0, 0.0, 590.0], "euler_deg": [0.0, 0.0, 0.0]},
    "goal": {"position_mm": [0.0, 0.0, 596.0], "euler_deg": [0.0, 0.0, 0.0]},
    "workspace": {"low_mm": [-40.0, -40.0, 540.0], "high_mm": [40.0, 40.0, 640.0]},
    "robot": {
        "strut_sizes": [
            {"name": "short", "length_min_mm": 600.0, "length_max_mm": 686.0, "colour": "blue"},
            {
                "name": "long",
                "length_min_mm": 684.0,
                "length_max_mm": 760.0,
                "graduation_mm": 1.0,
                "colour": "green",
            },
        ]
    },
    "structures_at_risk": [
        {
            "name": "anterior tibial artery",
            "location": "soft_tissue",
            "point_mm": [0.0, 40.0, 585.0],
            "weight": 0.5,
            "rate_mm_per_day": 0.5,
        }
    ],
    "start_date": "2027-03-01",
    "strut_colours": ["red", "orange", "yellow", "green", "blue", "purple"],
}


def _motion(case: dict[str, Any], schedule: str) -> dict[str, Any]:
    problem = problem_from_case(validate_case(case))
    pts = np.stack([problem.start.position_mm, problem.goal.position_mm])
    _, rots = interpolate(problem.start, problem.goal, np.array([0.0, 1.0]))
    opts = MotionOptions(schedule=schedule, compare_fits=False)
    return motion_result_json(problem, run_motion(problem, pts, rots, opts), opts)


def test_case_carries_the_clinical_entries_to_the_scene() -> None:
    problem = problem_from_case(validate_case(CASE))
    t = problem.scene.treatment
    assert t.start_date == datetime.date(2027, 3, 1)
    assert t.strut_colours[0] == "red" and t.structures_at_risk[0].weight == 0.5
    g = problem.scene.geometry
    assert [sz.name for sz in g.strut_sizes] == ["short", "long"]
    assert g.strut_active_sizes == (0,) * 6  # start ~683 mm: short; goal 688 mm is in long only
    declared = copy.deepcopy(CASE)
    declared["robot"]["strut_start_sizes"] = ["long", None, None, None, None, None]
    with pytest.raises(CaseValidationError) as err:
        validate_case(declared)  # strut 1 at 682.7 mm does not fit 'long' (684-760)
    assert err.value.problems[0].field == "robot.strut_sizes"
    assert "strut 1 length" in err.value.problems[0].message


@pytest.mark.parametrize(
    ("path", "value", "field"),
    [
        (("start_date",), "2027-02-30", "start_date"),
        (("strut_colours",), ["red"], "strut_colours"),
        (("robot", "strut_start_sizes"), ["huge"] + [None] * 5, "robot.strut_start_sizes"),
        (
            ("structures_at_risk", 0, "rate_mm_per_day"),
            0.0,
            "structures_at_risk[0].rate_mm_per_day",
        ),
        (("robot", "strut_sizes", 1, "length_max_mm"), 680.0, "robot.strut_sizes[1].length_max_mm"),
    ],
)
def test_bad_clinical_entries_name_field_and_value(
    path: tuple[str | int, ...], value: Any, field: str
) -> None:
    bad = copy.deepcopy(CASE)
    node: Any = bad
    for key in path[:-1]:
        node = node[key]
    node[path[-1]] = value
    with pytest.raises(CaseValidationError) as err:
        validate_case(bad, reachability=False)
    assert [p.field for p in err.value.problems] == [field]


def test_prescription_in_clinical_terms_json_and_csv() -> None:
    data = _motion(CASE, "fixator")
    assert data["certificate"]["passed"], data["certificate"]["failed"]
    sch = data["schedule"]
    assert sch["usable"], sch.get("reason")
    assert sch["duration_set_by"] == "structure 'anterior tibial artery' at 0.5 mm/day"
    assert sch["start_date"] == "2027-03-01" and sch["strut_colours"][5] == "purple"
    rows = sch["rows"]
    start = datetime.date(2027, 3, 1)
    for r in rows:  # day 0 = the readings as mounted, on the start date
        assert r["date"] == (start + datetime.timedelta(days=r["day"])).isoformat()
    assert sch["end_date"] == rows[-1]["date"]
    assert rows[0]["strut_sizes"] == ["short"] * 6 and rows[0]["flags"] == ["start"]
    swaps = [w for r in rows for w in r["swap"]]
    assert sorted(w["strut"] for w in swaps) == list(range(1, 7))
    assert all((w["from"], w["to"]) == ("short", "long") for w in swaps)
    assert max(sch["structures_at_risk"][0]["day_travel_mm"]) <= 0.5 + 1e-9
    text = schedule_csv_text(sch)
    table = list(csv.DictReader(io.StringIO(text or "")))
    assert table[0]["date"] == "2027-03-01"
    assert table[0]["strut_colours"].split() == [
        f"{i}:{c}" for i, c in enumerate(CASE["strut_colours"], start=1)
    ]
    assert table[-1]["date"] == sch["end_date"] and table[-1]["strut_sizes"].endswith("6:long")
    assert {r["limit"] for r in table[1:]} <= {lim["limit"] for lim in sch["limits"]}
    # the print view: day, date, strut numbers with colours, readings, order, flags
    view = (prescription_text(sch) or "").splitlines()
    assert view[0].split()[:4] == ["Day", "Date", "1", "red"] and "6 purple" in view[0]
    assert view[1].split()[:3] == ["0", "2027-03-01", "682.67"] and view[1].endswith("start")
    swap_day = next(r for r in rows if r["swap"])
    line = next(v for v in view[1:] if v.split()[:2] == [str(swap_day["day"]), swap_day["date"]])
    assert swap_day["order"] in line and "swap strut" in line
    assert f"Duration set by {sch['duration_set_by']}." in view
    # the old columns come first, unchanged
    assert list(table[0])[:19] == (
        ["day", "session", "order"]
        + [f"strut{i}_mm" for i in range(1, 7)]
        + ["worst_clearance_mm", "travel_mm", "rotation_deg"]
        + ["x_mm", "y_mm", "z_mm", "euler_z_deg", "euler_y_deg", "euler_x_deg", "flag"]
    )


def test_robot_certificate_holds_the_mounted_sizes() -> None:
    """A robot cannot swap an actuator mid-motion: the same lengthening leaves the short
    size, and the certificate refuses it naming the rod-length condition."""
    data = _motion(CASE, "robot")
    assert not data["certificate"]["passed"]
    assert "rod_length" in data["certificate"]["failed"]
    assert data["schedule"]["usable"] is False
