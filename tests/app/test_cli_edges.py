"""The hardened edges of the CLI (issue 8): every case of the issue's list, as a user types it.

Each invalid input exits 2 with the field, the value and the limit on stderr
(and JSON on stdout with ``--json``), never a traceback; outputs are checked
before any work and never overwritten without ``--force``.
"""

from __future__ import annotations

import json
import os
from pathlib import Path
from typing import Any

import pytest

from app.cli import main


def _strict_json(text: str) -> Any:
    def no_constants(name: str) -> Any:
        raise AssertionError(f"bare {name} in JSON output")

    return json.loads(text, parse_constant=no_constants)


def run(capsys: pytest.CaptureFixture[str], *argv: str) -> tuple[int, str, str]:
    code = main(list(argv))
    out, err = capsys.readouterr()
    assert "Traceback" not in err and "Traceback" not in out
    assert "internal error" not in err
    return code, out, err


def invalid(capsys: pytest.CaptureFixture[str], *argv: str) -> tuple[str, dict[str, Any] | None]:
    """Run, expect exit 2; the stderr and, with --json, the parsed stdout."""
    code, out, err = run(capsys, *argv)
    assert code == 2, (out, err)
    assert "error:" in err
    data = _strict_json(out) if "--json" in argv and out.strip() else None
    return err, data


@pytest.fixture
def case_dict(paper_case_path: Path) -> dict[str, Any]:
    return json.loads(paper_case_path.read_text())


def write_case(tmp_path: Path, data: Any, name: str = "case.json") -> str:
    path = tmp_path / name
    path.write_text(json.dumps(data))
    return str(path)


# ---------------------------------------------------------------- flags
def test_plan_negative_seed(paper_case_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    err, data = invalid(capsys, "plan", str(paper_case_path), "--seed", "-1", "--json")
    assert "--seed" in err and "-1" in err
    assert data is not None
    assert data["problems"] == [
        {
            "field": "--seed",
            "message": "Input should be greater than or equal to 0",
            "value": -1,
            "limit": 0,
        }
    ]


def test_bench_zero_repetitions(paper_case_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    err, _ = invalid(capsys, "bench", str(paper_case_path), "--repetitions", "0")
    assert "--repetitions" in err and "value 0" in err and "[1, 100000]" in err


@pytest.mark.parametrize(
    ("flag", "value", "limit"),
    [("--workers", "0", "[1, 64]"), ("--ompl-budget", "-1", "(0, 60]")],
)
def test_bench_bounded_flags(
    paper_case_path: Path, capsys: pytest.CaptureFixture[str], flag: str, value: str, limit: str
) -> None:
    err, _ = invalid(capsys, "bench", str(paper_case_path), flag, value, "--no-ompl")
    assert flag in err and limit in err


@pytest.mark.parametrize("value", ["nan", "inf", "-1", "0", "1e400", "abc", "9" * 5000])
def test_plan_float_flags_are_finite_and_bounded(
    paper_case_path: Path, capsys: pytest.CaptureFixture[str], value: str
) -> None:
    err, _data = invalid(capsys, "plan", str(paper_case_path), "--smooth", "--v-max-mm-s", value)
    assert "--v-max-mm-s" in err


def test_unknown_planner_is_json_with_json(
    paper_case_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    err, data = invalid(capsys, "plan", str(paper_case_path), "--planner", "foo", "--json")
    assert data is not None and data["problems"][0]["field"] == "--planner"
    assert (
        data["problems"][0]["value"] == "foo"
        and "improved-rrt-star" in data["problems"][0]["limit"]
    )
    assert "invalid choice: 'foo'" in err


# ---------------------------------------------------------------- case files
def test_case_path_is_a_directory(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    err, data = invalid(capsys, "plan", str(tmp_path), "--json")
    assert data is not None and data["problems"][0]["field"] == "case"
    assert "is a directory" in err


def test_case_path_is_dev_zero(capsys: pytest.CaptureFixture[str]) -> None:
    if not os.path.exists("/dev/zero"):
        pytest.skip("no /dev/zero")
    err, data = invalid(capsys, "kinematics", "/dev/zero", "--json")
    assert "more than the limit of 1000000 bytes" in err
    assert data is not None and data["problems"][0]["limit"] == 1_000_000


def test_case_too_many_bytes(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    path = tmp_path / "big.json"
    path.write_bytes(b" " * 1_000_001 + b"{}")
    err, _ = invalid(capsys, "kinematics", str(path))
    assert "1000003 bytes" in err and "1000000" in err


def test_latin1_bytes(
    tmp_path: Path, case_dict: dict[str, Any], capsys: pytest.CaptureFixture[str]
) -> None:
    case_dict["name"] = "Müller"
    path = tmp_path / "latin1.json"
    path.write_bytes(json.dumps(case_dict, ensure_ascii=False).encode("latin-1"))
    err, _ = invalid(capsys, "plan", str(path))
    assert "not UTF-8" in err and "0xfc" in err


def test_deep_nesting(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    path = tmp_path / "deep.json"
    path.write_text("[" * 100_000 + "]" * 100_000)
    err, data = invalid(capsys, "kinematics", str(path), "--json")
    assert data is not None and data["problems"][0]["limit"] == 32
    assert "nested deeper than 32" in err


def test_5000_digit_number(
    tmp_path: Path, case_dict: dict[str, Any], capsys: pytest.CaptureFixture[str]
) -> None:
    text = json.dumps(case_dict).replace(
        '"goal_tolerance_mm": 1.0', '"goal_tolerance_mm": ' + "9" * 5000
    )
    path = tmp_path / "digits.json"
    path.write_text(text)
    err, _ = invalid(capsys, "plan", str(path))
    assert "5000 characters" in err and "limit of 64" in err


@pytest.mark.parametrize("literal", ["NaN", "Infinity", "-Infinity"])
def test_non_json_constants(
    tmp_path: Path, case_dict: dict[str, Any], capsys: pytest.CaptureFixture[str], literal: str
) -> None:
    text = json.dumps(case_dict).replace(
        '"goal_tolerance_mm": 1.0', f'"goal_tolerance_mm": {literal}'
    )
    path = tmp_path / "nan.json"
    path.write_text(text)
    err, _ = invalid(capsys, "kinematics", str(path))
    assert literal.lstrip("-") in err


@pytest.mark.parametrize("bad", [True, "7.5", [7.5], None])
def test_strict_types(
    tmp_path: Path, case_dict: dict[str, Any], capsys: pytest.CaptureFixture[str], bad: Any
) -> None:
    case_dict["obstacles"][0]["radius_mm"] = bad
    _err, data = invalid(capsys, "kinematics", write_case(tmp_path, case_dict), "--json")
    assert data is not None
    assert data["problems"][0]["field"] == "obstacles[0].radius_mm"
    assert data["problems"][0]["value"] == bad


def test_integer_millimetres_are_still_numbers(
    tmp_path: Path, case_dict: dict[str, Any], capsys: pytest.CaptureFixture[str]
) -> None:
    case_dict["obstacles"][0]["radius_mm"] = 7
    code, out, _ = run(capsys, "kinematics", write_case(tmp_path, case_dict), "--json")
    assert code == 0 and _strict_json(out)["start"]["feasible"] is True


# ------------------------------------------------------------ same verdict
def _bone_start_case(case: dict[str, Any]) -> dict[str, Any]:
    case["bone_cylinder"] = {
        "center_xy_mm": [10.0, 10.0],
        "radius_mm": 5.0,
        "z_min_mm": 500.0,
        "z_max_mm": 570.0,
    }
    return case


def _singular_robot_case(case: dict[str, Any]) -> dict[str, Any]:
    # equal rings, joints at equal angles: at any untilted pose all six rods are parallel
    angles = [0.0, 60.0, 120.0, 180.0, 240.0, 300.0]
    case["robot"].update(
        base_radius_mm=150.0,
        platform_radius_mm=150.0,
        base_joint_angles_deg=angles,
        platform_joint_angles_deg=angles,
    )
    case["start"] = {"position_mm": [10.0, 10.0, 600.0], "euler_deg": [0.0, 0.0, 0.0]}
    return case


@pytest.mark.parametrize(
    ("make", "field", "words"),
    [
        (_bone_start_case, "start.position_mm", "inside the proximal bone cylinder"),
        (_singular_robot_case, "goal", "singular"),
    ],
)
def test_kinematics_plan_and_schema_give_the_same_verdict(
    tmp_path: Path,
    case_dict: dict[str, Any],
    capsys: pytest.CaptureFixture[str],
    make: Any,
    field: str,
    words: str,
) -> None:
    from app.schemas.case import CaseValidationError, validate_case

    data = make(case_dict)
    path = write_case(tmp_path, data)
    verdicts = []
    for command in ("kinematics", "plan"):
        err, out = invalid(capsys, command, path, "--json")
        assert out is not None and words in err
        verdicts.append(out["problems"])
    with pytest.raises(CaseValidationError) as info:
        validate_case(data)  # what POST /cases runs
    verdicts.append([p.model_dump() for p in info.value.problems])
    assert verdicts[0] == verdicts[1] == json.loads(json.dumps(verdicts[2]))
    assert field in {p["field"] for p in verdicts[0]}
    assert "Infinity" not in json.dumps(verdicts[0])


# ------------------------------------------------------------ sizes up front
def test_tiny_velocity_is_refused_before_planning(
    paper_case_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    err, data = invalid(
        capsys,
        "plan",
        str(paper_case_path),
        "--schedule",
        "robot",
        "--v-max-mm-s",
        "1e-6",
        "--json",
    )
    assert data is not None
    (p,) = data["problems"]
    assert p["field"] == "--v-max-mm-s" and p["value"] == 1e-6 and p["limit"] == 200_000
    assert "rod 1 must change by 84.43 mm" in err


def test_tiny_fixator_rate_is_refused_before_planning(
    paper_case_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    err, data = invalid(
        capsys,
        "plan",
        str(paper_case_path),
        "--schedule",
        "fixator",
        "--rate-mm-per-day",
        "1e-6",
        "--json",
    )
    assert data is not None
    assert [p["field"] for p in data["problems"]] == ["--rate-mm-per-day"]
    assert data["problems"][0]["limit"] == 3650
    assert "42.43 mm" in err


def test_condition_number_limit_below_the_start_is_refused(
    paper_case_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    err, _ = invalid(
        capsys, "plan", str(paper_case_path), "--smooth", "--condition-number-max", "1.5"
    )
    assert "--condition-number-max" in err and "no motion from it can be certified" in err


# ------------------------------------------------------------ output files
@pytest.mark.parametrize(
    ("target", "words"),
    [
        ("{tmp}", "is a directory"),
        ("{tmp}/missing/rx.csv", "does not exist"),
        ("/dev/full", "not a regular file"),
    ],
)
def test_schedule_csv_bad_targets_before_planning(
    tmp_path: Path,
    paper_case_path: Path,
    capsys: pytest.CaptureFixture[str],
    target: str,
    words: str,
) -> None:
    path = target.format(tmp=tmp_path)
    err, data = invalid(
        capsys,
        "plan",
        str(paper_case_path),
        "--schedule",
        "robot",
        "--schedule-csv",
        path,
        "--force",
        "--json",
    )
    assert data is not None and data["problems"][0]["field"] == "--schedule-csv"
    assert words in err


def test_schedule_csv_needs_a_schedule(
    tmp_path: Path, paper_case_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    err, _ = invalid(
        capsys, "plan", str(paper_case_path), "--smooth", "--schedule-csv", str(tmp_path / "x.csv")
    )
    assert "needs --schedule" in err


def test_bench_json_into_missing_folder_fails_before_the_work(
    tmp_path: Path, paper_case_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    err, _ = invalid(
        capsys,
        "bench",
        str(paper_case_path),
        "--repetitions",
        "100000",  # would take hours if it ran first
        "--json",
        str(tmp_path / "missing" / "out.json"),
        "--no-ompl",
    )
    assert "--json" in err and "does not exist" in err


def test_bench_existing_csv_needs_force(
    tmp_path: Path, paper_case_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    (tmp_path / "out.csv").write_text("keep me")
    err, _ = invalid(
        capsys, "bench", str(paper_case_path), "--json", str(tmp_path / "out.json"), "--no-ompl"
    )
    assert "already exists; add --force" in err
    assert (tmp_path / "out.csv").read_text() == "keep me"
    assert not (tmp_path / "out.json").exists()


def test_schedule_csv_is_not_overwritten_without_force_and_is_atomic_with_it(
    tmp_path: Path,
    paper_case_path: Path,
    capsys: pytest.CaptureFixture[str],
    monkeypatch: pytest.MonkeyPatch,
) -> None:
    target = tmp_path / "rx.csv"
    target.write_text("previous prescription\n")
    argv = ["plan", str(paper_case_path), "--schedule", "robot", "--schedule-csv", str(target)]
    err, _ = invalid(capsys, *argv)
    assert "already exists; add --force" in err
    assert target.read_text() == "previous prescription\n"

    # a disk that fills up while writing: the old file stays whole, no temp file is left
    import app.commands.output as output

    def full(fd: int) -> None:
        raise OSError(28, "No space left on device")

    monkeypatch.setattr(output.os, "fsync", full)
    code, out, err = run(capsys, *argv, "--force")
    assert code == 2 and "No space left on device" in err
    assert "CERTIFIED" in out.splitlines()[-1]  # the plan itself is still shown
    assert target.read_text() == "previous prescription\n"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["rx.csv"]
    monkeypatch.undo()

    code, out, _ = run(capsys, *argv, "--force")
    assert code == 0
    lines = target.read_text().splitlines()
    assert lines[0].startswith("t_s,rod1_mm") and len(lines) > 100
    assert sorted(p.name for p in tmp_path.iterdir()) == ["rx.csv"]


# ------------------------------------------------------------ verdict line
def test_text_ends_with_one_verdict_line_for_a_failed_certificate(
    paper_case_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    code, out, _ = run(
        capsys, "plan", str(paper_case_path), "--seed", "0", "--smooth", "--fit", "single"
    )
    assert code == 1
    lines = out.strip().splitlines()
    assert lines[-1].startswith("NOT CERTIFIED: ") and "fk_position_deviation" in lines[-1]
    assert "exact - reached the goal" not in out
    assert sum(1 for line in lines if "CERTIFIED" in line) == 1


def test_text_verdict_of_a_fixator_names_days_and_final_error(
    paper_case_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    code, out, _ = run(capsys, "plan", str(paper_case_path), "--seed", "1", "--schedule", "fixator")
    assert code == 0
    last = out.strip().splitlines()[-1]
    assert last.startswith("CERTIFIED: fixator prescription of ") and " days, final error " in last


def test_text_verdict_of_a_path_only(
    paper_case_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    code, out, _ = run(capsys, "plan", str(paper_case_path), "--planner", "rrt-connect")
    assert code == 0
    assert out.strip().splitlines()[-1].startswith("NOT CERTIFIED: a path only")


def test_start_inside_the_execution_buffer_is_refused_naming_the_buffer(
    tmp_path: Path, case_dict: dict[str, Any], capsys: pytest.CaptureFixture[str]
) -> None:
    case_dict["start"]["position_mm"] = [5.0, 5.0, 572.2]  # 0.3 mm outside the 7.5 mm sphere
    path = write_case(tmp_path, case_dict)
    assert run(capsys, "kinematics", path)[0] == 0  # a valid case ...
    err, data = invalid(capsys, "plan", path, "--schedule", "fixator", "--json")
    assert data is not None  # ... but inside the fixator's 0.5 mm planning buffer
    (p,) = data["problems"]
    assert p["field"] == "--clearance-buffer-mm" and p["value"] == 0.5
    assert "0.200 mm inside keep-out sphere 0" in err
