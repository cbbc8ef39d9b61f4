"""``hexaplan follow-up``: the continued prescription, the new case version, exit 2 on bad input."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from app.cli import main
from app.schemas.case import load_case
from planning.pose import Pose
from planning.residual import compose, readings_on_day
from planning.robot import default_geometry, forward_kinematics

ROOT = Path(__file__).resolve().parents[2]
CASE = str(ROOT / "examples" / "paper_case.json")


def test_follow_up_cli(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    plan_path = tmp_path / "plan.json"
    assert main(["plan", CASE, "--schedule", "fixator", "--rate-mm-per-day", "2", "--json"]) == 0
    plan_path.write_text(capsys.readouterr().out)
    plan = json.loads(plan_path.read_text())
    day = 60
    q = readings_on_day(plan["schedule"], day)
    ring = forward_kinematics(default_geometry(), q, [10.0, 10.0, 560.0]).pose(0)
    a = compose(ring, Pose.from_euler_deg([1.5, -1.0, 0.8], [1.0, -0.8, 0.6]))
    args = [
        "follow-up",
        CASE,
        str(plan_path),
        "--readings",
        *[f"{x:.17g}" for x in q],
        "--measured-position",
        *[f"{x:.17g}" for x in a.position_mm],
        "--measured-euler",
        *[f"{x:.17g}" for x in a.euler_deg],
        "--json",
    ]
    # a day beyond the prescription: exit 2, naming the flag, the value and the limit
    last = plan["schedule"]["total_days"]
    assert main([*args, "--day", str(last + 5)]) == 2
    err = json.loads(capsys.readouterr().out)["problems"][0]
    assert (err["field"], err["value"], err["limit"]) == ("--day", last + 5, last)

    out_case = tmp_path / "follow-up-case.json"
    assert main([*args, "--day", str(day), "--out-case", str(out_case)]) == 0
    data = json.loads(capsys.readouterr().out)
    rx = data["prescription"]
    assert rx["first_day"] == day + 1 and rx["last_day"] == day + rx["correction_days"]
    days = [r["day"] for r in rx["rows"]]
    assert days == sorted(days) and days[-1] == rx["last_day"]
    np.testing.assert_allclose(data["correction"]["reading_differences_mm"], 0.0, atol=1e-9)
    # the new case version loads (validated) and carries the follow-up record
    case = load_case(out_case)
    assert case.follow_up is not None and case.follow_up.day == day
    np.testing.assert_allclose(case.start.position_mm, a.position_mm, atol=1e-9)
    # it is not overwritten without --force
    assert main([*args, "--day", str(day), "--out-case", str(out_case)]) == 2
    assert "--out-case" in capsys.readouterr().err
