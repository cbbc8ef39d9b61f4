"""The clinical entry of a case: schema, derivation, 422s, CLI and plan blocks."""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from app.cli import main
from app.schemas.case import CaseValidationError, validate_case
from app.services.clinical import clinical_json
from planning.deformity import (
    DeformityParameters,
    MountingParameters,
    neutral_pose,
    poses_from_deformity,
)
from planning.robot import default_geometry, rod_lengths_mm

ROOT = Path(__file__).resolve().parents[2]
EXAMPLE = ROOT / "examples" / "clinical_case.json"


def radiographic_case(**deformity: Any) -> dict[str, Any]:
    """A right limb, proximal reference, neutral frame at 600 mm, origin 300 mm distal."""
    return {
        "name": "clinical",
        "clinical": {
            "side": "right",
            "deformity": deformity,
            "mounting": {"axial_offset_mm": 300.0},
            "frame": {"corrected_separation_mm": 600.0},
        },
    }


def problems(data: dict[str, Any]) -> list[dict[str, Any]]:
    with pytest.raises(CaseValidationError) as err:
        validate_case(data)
    return [p.model_dump() for p in err.value.problems]


def test_labels_and_signed_numbers_give_the_same_poses() -> None:
    labelled = validate_case(
        radiographic_case(
            ap_angulation={"deg": 4, "label": "valgus"},
            lateral_translation={"mm": 2, "label": "posterior"},
            axial_rotation={"deg": 6, "label": "external"},
            axial_translation={"mm": 5, "label": "short"},
        )
    )
    signed = validate_case(
        radiographic_case(
            ap_angulation_deg=-4,
            lateral_translation_mm=-2,
            axial_rotation_deg=-6,
            axial_translation_mm=-5,
        )
    )
    assert labelled.start == signed.start and labelled.goal == signed.goal
    want, _ = poses_from_deformity(
        DeformityParameters(
            ap_angulation_deg=-4,
            lateral_translation_mm=-2,
            axial_rotation_deg=-6,
            axial_translation_mm=-5,
        ),
        MountingParameters(axial_offset_mm=300.0),
        side="right",
        reference="proximal",
        goal=neutral_pose(600.0),
    )
    np.testing.assert_allclose(signed.start.position_mm, want.position_mm, atol=1e-12)
    np.testing.assert_allclose(signed.goal.position_mm, [0.0, 0.0, 600.0])
    # the workspace is derived around the two ends
    lo, hi = np.array(signed.workspace.low_mm), np.array(signed.workspace.high_mm)
    assert np.all(lo < want.position_mm) and np.all(want.position_mm < hi)


def test_the_stored_case_keeps_the_entry_and_the_derived_poses_and_validates_to_itself() -> None:
    case = validate_case(json.loads(EXAMPLE.read_text()))
    dumped = case.model_dump(mode="json")
    assert dumped["clinical"]["deformity"]["ap_angulation"] == {"deg": 6.0, "label": "varus"}
    assert dumped["start"]["position_mm"] and dumped["goal"]["position_mm"]
    assert dumped["robot"]["base_radius_mm"] == 450.0  # from the 900 mm ring
    again = validate_case(json.loads(json.dumps(dumped)))
    assert again == case


def test_the_example_starts_where_its_struts_put_it_and_corrects_the_entered_deformity() -> None:
    case = validate_case(json.loads(EXAMPLE.read_text()))
    struts = case.clinical.frame.strut_lengths_mm  # type: ignore[union-attr]
    start = case.start.to_pose()
    lengths = rod_lengths_mm(default_geometry(), start.position_mm, start.rotation)[0]
    np.testing.assert_allclose(lengths, struts, atol=1e-8)
    block = clinical_json(case)
    assert block["start_from"] == "struts"
    assert block["mounting_check"]["within_tolerance"] is True
    assert block["deformity"]["labelled"]["axial_rotation"] == {"value": 8.0, "label": "external"}


def _field(found: list[dict[str, Any]], field: str) -> dict[str, Any]:
    hits = [p for p in found if p["field"] == field]
    assert hits, found
    return hits[0]


@pytest.mark.parametrize(
    ("deformity", "field", "limit"),
    [
        ({"ap_angulation_deg": 90}, "clinical.deformity.ap_angulation_deg", 90.0),
        ({"lateral_angulation_deg": -91.5}, "clinical.deformity.lateral_angulation_deg", -90.0),
        (
            {"ap_angulation": {"deg": 95, "label": "varus"}},
            "clinical.deformity.ap_angulation.deg",
            90.0,
        ),
        (
            {"ap_angulation": {"deg": 5, "label": "sideways"}},
            "clinical.deformity.ap_angulation.label",
            None,
        ),
    ],
)
def test_impossible_angles_are_422_with_field_value_and_limit(deformity, field, limit) -> None:
    p = _field(problems(radiographic_case(**deformity)), field)
    if limit is not None:
        assert p["limit"] == limit


def test_a_negative_ring_diameter_is_refused() -> None:
    data = radiographic_case()
    data["clinical"]["frame"]["proximal_ring_diameter_mm"] = -300
    p = _field(problems(data), "clinical.frame.proximal_ring_diameter_mm")
    assert p["value"] == -300 and p["limit"] == 0.01  # MIN_SIZE_MM
    # only the clinician's own field: the workspace (derived, never typed) is not named
    assert [q["field"] for q in problems(data)] == ["clinical.frame.proximal_ring_diameter_mm"]


def test_both_forms_of_one_value_and_an_empty_frame_are_refused() -> None:
    data = radiographic_case(ap_angulation_deg=5, ap_angulation={"deg": 5, "label": "varus"})
    p = _field(problems(data), "clinical.deformity")
    assert "not both" in p["message"]
    data = radiographic_case()
    data["clinical"]["frame"] = {}
    assert "strut_lengths_mm" in _field(problems(data), "clinical.frame")["message"]


def test_a_given_start_must_agree_with_the_entry() -> None:
    data = radiographic_case(ap_angulation_deg=5)
    data["start"] = {"position_mm": [0.0, 0.0, 590.0], "euler_deg": [0.0, 0.0, 0.0]}
    p = _field(problems(data), "clinical")
    assert "start disagrees with the start derived from the clinical entry" in p["message"]


def test_ring_diameters_must_agree_with_a_given_robot() -> None:
    data = radiographic_case()
    data["clinical"]["frame"]["distal_ring_diameter_mm"] = 320
    data["robot"] = {"platform_radius_mm": 150.0}
    assert (
        "disagrees with robot.platform_radius_mm" in _field(problems(data), "clinical")["message"]
    )


def test_struts_no_frame_can_have_are_refused() -> None:
    data = radiographic_case()
    data["clinical"]["frame"] = {"strut_lengths_mm": [100, 100, 100, 3000, 100, 100]}
    p = _field(problems(data), "clinical")
    assert "forward kinematics did not converge" in p["message"]


def test_an_unreachable_derived_start_says_it_was_derived() -> None:
    found = problems(radiographic_case(ap_angulation_deg=45))
    starts = [p for p in found if p["field"].startswith("start")]
    assert starts and all("derived from the clinical entry" in p["message"] for p in starts)


def test_a_strut_mismatch_is_reported() -> None:
    # the struts were set for 8 deg of varus; the radiographs were read as 5 deg
    true_start, _ = poses_from_deformity(
        DeformityParameters(ap_angulation_deg=8.0),
        MountingParameters(axial_offset_mm=300.0),
        side="right",
        reference="proximal",
        goal=neutral_pose(600.0),
    )
    struts = rod_lengths_mm(default_geometry(), true_start.position_mm, true_start.rotation)[0]
    data = radiographic_case(ap_angulation_deg=5.0)
    data["clinical"]["frame"]["strut_lengths_mm"] = [float(x) for x in struts]
    case = validate_case(data)
    check = clinical_json(case)["mounting_check"]
    assert check["within_tolerance"] is False
    assert check["rotation_error_deg"] == pytest.approx(3.0, abs=1e-6)
    assert check["strut_deformity"]["signed"]["ap_angulation_deg"] == pytest.approx(8.0, abs=1e-6)
    assert "BEYOND the tolerance" in check["message"]
    # the plan starts where the frame is: the struts as mounted
    assert float(np.linalg.norm(case.start.to_pose().position_mm - true_start.position_mm)) < 1e-6


def test_cli_plan_carries_the_clinical_block_and_a_robot_deformity_track(capsys) -> None:
    code = main(["plan", str(EXAMPLE), "--seed", "0", "--schedule", "robot", "--json"])
    data = json.loads(capsys.readouterr().out)
    assert code == 0, data.get("verdict_reason")
    assert data["clinical"]["mounting_check"]["within_tolerance"] is True
    track = data["deformity_track"]
    assert track["kind"] == "robot" and len(track["t_s"]) == data["schedule"]["n_samples"]
    # the track starts at the entered deformity (the goal corrects it from the struts' pose)
    entered = data["clinical"]["deformity"]["signed"]
    for key, value in entered.items():
        assert track[key][0] == pytest.approx(value, abs=2e-4)
        assert track[key][-1] == pytest.approx(0.0, abs=2e-4)
    assert track["true_angulation_deg"][0] == pytest.approx(
        data["clinical"]["deformity"]["true_angulation_deg"], abs=2e-4
    )


def test_cli_plan_fixator_track_per_day(tmp_path, capsys) -> None:
    data = radiographic_case(ap_angulation_deg=2.0, axial_translation_mm=-3.0)
    path = tmp_path / "case.json"
    path.write_text(json.dumps(data))
    code = main(["plan", str(path), "--seed", "0", "--schedule", "fixator", "--json"])
    out = json.loads(capsys.readouterr().out)
    assert code == 0, out.get("verdict_reason")
    track = out["deformity_track"]
    assert track["kind"] == "fixator"
    assert track["day"] == list(range(out["schedule"]["total_days"] + 1))
    assert track["ap_angulation_deg"][0] == pytest.approx(2.0, abs=1e-3)
    assert track["axial_translation_mm"][0] == pytest.approx(-3.0, abs=1e-3)
    # at the end only the graduation's rounding is left
    assert abs(track["ap_angulation_deg"][-1]) < 0.1
    assert abs(track["axial_translation_mm"][-1]) < out["schedule"]["graduation_mm"]
    assert "mounting check: not checked" in _text_plan(path, capsys)


def _text_plan(path: Path, capsys) -> str:
    main(["plan", str(path), "--seed", "0"])
    return str(capsys.readouterr().out)


def test_a_plain_case_has_no_clinical_blocks(capsys) -> None:
    main(["plan", str(ROOT / "examples" / "paper_case.json"), "--seed", "0", "--json"])
    data = json.loads(capsys.readouterr().out)
    assert "clinical" not in data and "deformity_track" not in data


def test_remaining_deformity_along_the_path_when_no_schedule(capsys) -> None:
    main(["plan", str(EXAMPLE), "--seed", "1", "--json"])
    data = json.loads(capsys.readouterr().out)
    track = data["deformity_track"]
    assert track["kind"] == "path"
    assert len(track["waypoint"]) == len(data["waypoints"]["position_mm"])
    start = validate_case(json.loads(EXAMPLE.read_text())).start.to_pose()
    first = np.array(data["waypoints"]["position_mm"][0])
    assert float(np.linalg.norm(first - start.position_mm)) < 1e-9
    assert track["axial_rotation_deg"][0] == pytest.approx(-8.0, abs=2e-4)  # 8 deg external
    assert track["ap_angulation_deg"][-1] == pytest.approx(0.0, abs=1e-6)


def test_distal_reference_labels_map_through_the_reference() -> None:
    # with a distal reference the moving ring is the proximal one: "proximal" is toward it
    def case(mounting: dict[str, Any]) -> Any:
        data = radiographic_case(ap_angulation={"deg": 3, "label": "valgus"})
        data["clinical"]["reference"] = "distal"
        data["clinical"]["mounting"] = mounting
        return validate_case(data)

    labelled = case({"axial_offset": {"mm": 250, "label": "proximal"}})
    signed = case({"axial_offset_mm": 250.0})
    assert labelled.start == signed.start
    want, _ = poses_from_deformity(
        DeformityParameters(ap_angulation_deg=-3.0),
        MountingParameters(axial_offset_mm=250.0),
        side="right",
        reference="distal",
        goal=neutral_pose(600.0),
    )
    np.testing.assert_allclose(signed.start.position_mm, want.position_mm, atol=1e-12)
    assert case({"axial_offset": {"mm": 250, "label": "distal"}}).start != signed.start


def test_a_follow_up_version_of_a_clinical_case_starts_at_the_measured_pose() -> None:
    """The entry fixes the start at mounting; a follow-up version (with its record) starts
    where the radiographs measured the fragment, and its goal must still be the entry's."""
    stored = validate_case(json.loads(EXAMPLE.read_text())).model_dump(mode="json")
    start = stored["start"]
    moved = {
        "position_mm": [x + d for x, d in zip(start["position_mm"], (2.0, -1.0, 3.0), strict=True)],
        "euler_deg": [x + 1.0 for x in start["euler_deg"]],
    }
    ident = {"position_mm": [0.0, 0.0, 0.0], "euler_deg": [0.0, 0.0, 0.0]}
    record = {
        "previous_plan_id": "p1",
        "previous_case_version": 1,
        "day": 30,
        "strut_readings_mm": [650.0] * 6,
        "expected_readings_mm": [650.0] * 6,
        "measured_pose": moved,
        "predicted_pose": moved,
        "mounting": ident,
        "previous_mounting": ident,
        "platform_pose": moved,
        "platform_goal": stored["goal"],
    }
    without = {**stored, "start": moved}
    assert any(p["field"] == "clinical" for p in problems(without))
    case = validate_case({**without, "follow_up": record})
    np.testing.assert_allclose(case.start.position_mm, moved["position_mm"])
    assert case.clinical is not None  # the entry is kept: the track stays in clinical terms
    off_goal = {**without, "follow_up": record, "goal": moved}
    assert any(p["field"] == "clinical" for p in problems(off_goal))
