"""`hexaplan kinematics` end to end, in process and as the installed console script."""

from __future__ import annotations

import json
import shutil
import subprocess
from pathlib import Path

import pytest

from app.cli import main


def test_kinematics_json(paper_case_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["kinematics", str(paper_case_path), "--json"]) == 0
    data = json.loads(capsys.readouterr().out)
    g = data["geometry"]
    assert g["euler_convention"] == "ZYX"
    assert len(g["base_joints_mm"]) == 6 and len(g["base_joints_mm"][0]) == 3
    assert len(g["platform_joints_mm"]) == 6
    assert g["rod_length_min_mm"] == 569.0 and g["rod_length_max_mm"] == 800.0
    assert g["hinge_angle_max_deg"] == 70.0
    for key in ("start", "goal"):
        r = data[key]
        assert len(r["rod_lengths_mm"]) == 6
        assert len(r["hinge_angles_deg"]) == 12
        assert r["feasible"] is True and r["violations"] == []
        assert r["condition_number"] > 1.0
    assert data["start"]["position_mm"] == [10.0, 10.0, 560.0]
    assert data["start"]["euler_deg"] == pytest.approx([12.0, 15.0, 10.0])
    assert data["start"]["rod_lengths_mm"][0] == pytest.approx(607.391779, abs=1e-5)


def test_kinematics_table(paper_case_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["kinematics", str(paper_case_path)]) == 0
    out = capsys.readouterr().out
    assert "Euler convention ZYX" in out
    assert "607.392" in out and out.count("feasible") == 2


def test_infeasible_case_reports_violations(
    tmp_path: Path, paper_case_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    data = json.loads(paper_case_path.read_text())
    data["robot"]["rod_length_max_mm"] = 700.0
    case = tmp_path / "case.json"
    case.write_text(json.dumps(data))
    assert main(["kinematics", str(case), "--json"]) == 2
    captured = capsys.readouterr()
    out = json.loads(captured.out)
    assert out["problems"][0]["field"] == "start.rod_lengths[4]"
    assert "rod 4 length 706.5 mm exceeds the 700 mm maximum at the start pose" in captured.err


def test_missing_file(capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["kinematics", "/nonexistent/case.json"]) == 2
    assert "not found" in capsys.readouterr().err


@pytest.mark.skipif(shutil.which("hexaplan") is None, reason="console script not installed")
def test_console_script(paper_case_path: Path) -> None:
    out = subprocess.run(
        ["hexaplan", "kinematics", str(paper_case_path), "--json"],
        check=True,
        capture_output=True,
        text=True,
    ).stdout
    assert json.loads(out)["goal"]["feasible"] is True
