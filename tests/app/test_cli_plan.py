"""``hexaplan plan`` and ``hexaplan bench`` end to end."""

from __future__ import annotations

import json

import numpy as np
import pytest

from app.cli import main
from planning.planners import PLANNER_NAMES

REQUIRED = {
    "status",
    "planner",
    "seed",
    "path_length_mm",
    "rotation_deg",
    "path_nodes",
    "total_nodes",
    "node_utilization_pct",
    "time_s",
    "waypoints",
}


@pytest.mark.parametrize("planner", PLANNER_NAMES)
def test_plan_json(paper_case_path, capsys, planner):
    code = main(["plan", str(paper_case_path), "--planner", planner, "--seed", "3", "--json"])
    data = json.loads(capsys.readouterr().out)
    assert code == 0
    assert set(data) >= REQUIRED
    assert data["status"] == "exact" and data["planner"] == planner and data["seed"] == 3
    pos = np.array(data["waypoints"]["position_mm"])
    eul = np.array(data["waypoints"]["euler_deg"])
    assert pos.shape == eul.shape and pos.shape[1] == 3
    np.testing.assert_allclose(pos[0], [10, 10, 560])
    np.testing.assert_allclose(pos[-1], [0, 0, 600])
    np.testing.assert_allclose(eul[0], [12, 15, 10], atol=1e-6)
    np.testing.assert_allclose(eul[-1], [0, 0, 0], atol=1e-6)
    assert data["path_length_mm"] >= 45.10678
    assert data["raw"]["path_length_mm"] >= data["path_length_mm"] - 1e-9
    assert data["node_utilization_pct"] == pytest.approx(
        100 * data["path_nodes"] / data["total_nodes"], abs=1e-3
    )


def test_plan_same_seed_same_json(paper_case_path, capsys):
    main(["plan", str(paper_case_path), "--seed", "5", "--json", "--raw"])
    a = json.loads(capsys.readouterr().out)
    main(["plan", str(paper_case_path), "--seed", "5", "--json", "--raw"])
    b = json.loads(capsys.readouterr().out)
    assert a["waypoints"] == b["waypoints"] and a["postprocessed"] is False


def test_plan_invalid_start_is_invalid_input_like_kinematics(tmp_path, paper_case_path, capsys):
    case = json.loads(paper_case_path.read_text())
    case["start"]["position_mm"] = [5.0, 5.0, 583.0]  # inside the keep-out sphere
    path = tmp_path / "bad.json"
    path.write_text(json.dumps(case))
    verdicts = []
    for command in ("plan", "kinematics"):
        code = main([command, str(path), "--json"])
        captured = capsys.readouterr()
        data = json.loads(captured.out)
        assert code == 2, command
        assert data["problems"][0]["field"] == "start.position_mm"
        assert "keep-out radius 7.5 mm" in captured.err
        verdicts.append(data["problems"])
    assert verdicts[0] == verdicts[1]


def test_planner_still_reports_invalid_start_to_direct_callers(paper_case_path):
    from app.schemas.case import load_case
    from app.services.cases import problem_from_case
    from app.services.planning import plan_case_json

    case = load_case(paper_case_path)
    problem = problem_from_case(case)
    from dataclasses import replace

    from planning.pose import Pose

    bad = replace(problem, start=Pose.from_euler_deg([5.0, 5.0, 583.0], [12.0, 15.0, 10.0]))
    outcome = plan_case_json(bad)
    assert outcome.ok is False
    assert outcome.data["status"] == "invalid_start"
    assert "keep-out sphere 0" in outcome.data["reason"]
    assert outcome.data["waypoints"]["position_mm"] == []


def test_plan_text_and_bad_case(tmp_path, paper_case_path, capsys):
    assert main(["plan", str(paper_case_path), "--planner", "rrt-connect"]) == 0
    assert "waypoints" in capsys.readouterr().out
    bad = tmp_path / "bad.json"
    bad.write_text('{"start": 1}')
    assert main(["plan", str(bad), "--json"]) == 2
    assert "problems" in json.loads(capsys.readouterr().out)


def test_bench_json_and_csv(tmp_path, paper_case_path, capsys):
    out = tmp_path / "bench.json"
    code = main(
        [
            "bench",
            str(paper_case_path),
            "--repetitions",
            "2",
            "--json",
            str(out),
            "--no-ompl",
            "--workers",
            "1",
            "--planners",
            "rrt-star,improved-rrt-star",
        ]
    )
    assert code == 0
    printed = capsys.readouterr()
    assert "Table 1" in printed.out and "Table 2" in printed.out
    data = json.loads(out.read_text())
    assert [r["planner"] for r in data["rows"]] == ["rrt-star", "improved-rrt-star"]
    for row in data["rows"]:
        for key in (
            "mean_path_length_mm",
            "mean_path_nodes",
            "mean_total_nodes",
            "node_utilization_pct",
            "success_rate",
            "median_time_s",
        ):
            assert key in row
        assert 0 <= row["success_rate"] <= 1
    assert out.with_suffix(".csv").read_text().startswith("planner,")


def test_bench_refuses_a_planner_named_twice(paper_case_path, capsys):
    # as the REST body: a planner named twice ran every seed twice (two identical rows)
    code = main(["bench", str(paper_case_path), "--planners", "prm,prm", "--no-ompl"])
    assert code == 2
    err = capsys.readouterr().err
    assert "--planners" in err and "distinct" in err and "prm,prm" in err
